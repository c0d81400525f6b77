"""Grading support for the exercise notebooks: the checks the test cells call."""
