"""The study package's errors: one line a researcher can act on."""

from __future__ import annotations

from mtrc.errors import MtrcError, RefusedError


class StudyStoreError(MtrcError):
    """The study store cannot be opened or used (foreign, corrupt, too new, unwritable)."""

    code = "bad_store"


class PlanError(MtrcError):
    """A study plan (TOML) is malformed or names something that does not exist."""

    code = "bad_plan"


class StudyRefusedError(RefusedError):
    """A well-formed study action that the study's state does not allow (e.g. start a trial
    while another runs)."""
