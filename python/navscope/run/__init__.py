"""The road and what drives it: the pipeline from run to report (pipeline), the end-to-end demo (demo) and the tests of solutions (spec, with the built-in worlds' specs)."""
