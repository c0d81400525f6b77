"""The feedback's hidden tests: removed from the test cells the pages are made of."""

from __future__ import annotations

from nbgrader.preprocessors import ClearHiddenTests, GetGrades
from traitlets import Bool, List

__all__ = ["FeedbackHiddenTests"]


class FeedbackHiddenTests(ClearHiddenTests):
    """Remove the hidden test regions from the notebooks that feedback is made of.

    nbgrader 0.9 keeps them in the test cells' source of the autograded notebook. Unlike at
    release time, a stray delimiter in a student's own cell is not an error here.
    """

    enforce_metadata = Bool(False).tag(config=True)
    # nbconvert configures every preprocessor's display_data_priority (NbConvertBase's); nbgrader's
    # base class declares it unconfigurable, so traitlets would warn that the option is not
    # recognised. Configurable, as nbgrader's own GetGrades declares it, it is taken quietly.
    display_data_priority = List(GetGrades.display_data_priority.default()).tag(config=True)
