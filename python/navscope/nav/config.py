"""Configuration of a run: IcpParams overrides per VO variant, and plug-in sections, from a YAML file.

```yaml
vo:                    # overrides for every VO variant (navscope.icp.params.IcpParams fields)
  max_iterations: 50
vo-interp-dist:        # overrides for one variant, on top of ``vo``
  dmax: 0.3
my-solution:           # a plug-in's own section, passed to its ``run(dataset, config)`` as a dict
  window: 5
```

Every key is checked: a top-level key that names no solution, a parameter that IcpParams does not have, a key
in the section of a solution that takes none (``encoder``, ``ins``, ``ground-truth``, imported trajectories) or
not among a plug-in's declared ``config_keys``, a boolean or non-finite number for a parameter, and a file that
starts with a UTF-8 byte order mark are refused with a :class:`~navscope.errors.ConfigError` that names the
file, the key and what is allowed.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from navscope.base import yamlsafe
from navscope.errors import ConfigError
from navscope.icp.params import IcpParams
from navscope.nav.solutions import builtin_solutions

__all__ = ["RunConfig", "load_config"]


def _validate_params(params: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Check IcpParams overrides (:meth:`navscope.icp.params.IcpParams.make`, the one validation of a parameter's
    value): unknown keys and bad values are refused, naming the file and the key."""
    if not isinstance(params, Mapping):
        raise ConfigError(f"{where}: expected a mapping of IcpParams fields, found {type(params).__name__}")
    if "variant" in params:
        raise ConfigError(f"{where}: 'variant' is chosen by the solution name (vo-<variant>), not in the config")
    for key in params:
        if key not in IcpParams.model_fields:
            known = ", ".join(sorted(IcpParams.model_fields))
            raise ConfigError(f"{where}: unknown parameter {key!r}; IcpParams has: {known}")
    IcpParams.make_in(f"{where}.", **{str(k): v for k, v in params.items()})
    return dict(params)


@dataclass
class RunConfig:
    """What a run is configured with. ``vo`` = common overrides, ``variants`` = per-variant overrides."""

    vo: dict[str, Any] = field(default_factory=dict)
    variants: dict[str, dict[str, Any]] = field(default_factory=dict)
    plugins: dict[str, Any] = field(default_factory=dict)
    source: str | None = None

    def icp_params(self, solution: str) -> dict[str, Any]:
        """The IcpParams overrides for VO solution ``solution`` (e.g. ``vo-nn-at``): ``vo``, then the solution's
        own section (the variant's defaults are the core's, applied by the solution)."""
        return {**self.vo, **self.variants.get(solution, {})}

    def for_solution(self, solution: Any) -> dict[str, Any]:
        """What ``solution.run`` is given as its ``config``: IcpParams overrides for a solution that takes them
        (``takes_icp_params``), else its own section."""
        if getattr(solution, "takes_icp_params", False):
            return self.icp_params(solution.name)
        return self.section(solution.name)

    def section(self, solution: str) -> dict[str, Any]:
        """A plug-in's own section (an empty dict when absent)."""
        return dict(self.plugins.get(solution, {}) or {})

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "vo": dict(self.vo),
            "variants": {k: dict(v) for k, v in self.variants.items()},
            "plugins": dict(self.plugins),
        }


def _section_keys(name: str, solutions: Mapping[str, Any] | None) -> set[str] | None:
    """The keys a solution's section may have: its ``config_keys`` when it declares them (none for the built-in
    pose streams and imported trajectories), else None (not checked: the plug-in reads its dict)."""
    sol = (builtin_solutions() if solutions is None else solutions).get(name)
    if sol is None:
        return None
    keys = getattr(sol, "config_keys", None)
    return {str(k) for k in keys} if keys is not None else None


def load_config(
    config: str | Path | Mapping[str, Any] | RunConfig | None,
    known: Iterable[str],
    vo_names: Iterable[str],
    solutions: Mapping[str, Any] | None = None,
) -> RunConfig:
    """Read and validate a run configuration.

    ``known`` are the solution names that may carry a section (built-in, plug-in and imported), ``vo_names``
    those that are VO variants (their sections are IcpParams overrides). ``solutions`` (name -> solution) lets
    the sections be checked: the built-in pose-stream solutions and imported trajectories take no keys, a
    plug-in that has a ``config_keys`` attribute takes those; a file with a UTF-8 byte order mark, a boolean or
    non-finite number for a parameter, or an unknown key is refused naming the file and the key.
    """
    if config is None:
        return RunConfig()
    if isinstance(config, RunConfig):
        return config
    where = "config"
    if isinstance(config, (str, Path)):
        path = Path(config)
        where = str(path)
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read the configuration ({exc.strerror or exc})") from None
        if raw.startswith(b"\xef\xbb\xbf"):
            raise ConfigError(f"{path}: starts with a UTF-8 byte order mark (BOM); save it as UTF-8 without BOM")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
        try:
            data = yamlsafe.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = f":{mark.line + 1}" if mark is not None else ""
            raise ConfigError(f"{path}{line}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
        if data is None:
            data = {}
    else:
        data = config
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping at the top level, found {type(data).__name__}")
    known = set(known)
    vo_names = set(vo_names)
    cfg = RunConfig(source=str(Path(config).resolve()) if isinstance(config, (str, Path)) else None)
    for key, value in data.items():
        key = str(key)
        if key == "vo":
            cfg.vo = _validate_params(value or {}, f"{where}: vo")
        elif key in vo_names or (key.startswith("vo-") and key not in known):
            if key not in vo_names:
                raise ConfigError(f"{where}: unknown VO variant {key!r}; known: {', '.join(sorted(vo_names))}")
            cfg.variants[key] = _validate_params(value or {}, f"{where}: {key}")
        elif key in known:
            if value is not None and not isinstance(value, Mapping):
                raise ConfigError(f"{where}: {key}: expected a mapping, found {type(value).__name__}")
            allowed = _section_keys(key, solutions)
            if allowed is not None:
                for k in value or {}:
                    if str(k) not in allowed:
                        took = (
                            f"takes: {', '.join(sorted(allowed))}"
                            if allowed
                            else "takes no configuration (remove the section or its keys)"
                        )
                        raise ConfigError(f"{where}: {key}: unknown key {str(k)!r}; the solution {key!r} {took}")
            cfg.plugins[key] = dict(value or {})
        else:
            raise ConfigError(
                f"{where}: unknown key {key!r}; allowed: 'vo', a VO variant ({', '.join(sorted(vo_names))}) "
                f"or a solution name ({', '.join(sorted(known - vo_names)) or 'none'})"
            )
    return cfg
