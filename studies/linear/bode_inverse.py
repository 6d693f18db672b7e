"""The ``bode-inverse`` study (defined in :mod:`studies.linear.bode`)."""

from studies.linear.bode import STUDY_INVERSE as STUDY

__all__ = ["STUDY"]
