"""Studies of the matcher at the algorithm level: one scan pair, every VO variant, iteration by iteration
(:mod:`navscope.analysis.pair`), the study ``navscope analyze`` writes and the report's drill-down embeds."""

from navscope.analysis.pair import PairStudy, VariantStudy, scan_xy, study_pair

__all__ = ["PairStudy", "VariantStudy", "scan_xy", "study_pair"]
