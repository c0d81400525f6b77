"""The instructor's round trip on real nbgrader, on the course graded once for the session.

The graded course (``tests/graded_course.py``, the ``graded_course`` fixture of ``conftest.py``):
the releases generated (they must equal ``exercises/``); the complete solutions, the blank
releases and submissions with typical mistakes handed in, one of them through an LMS-style zip,
and all graded with ``scripts/grade-class.sh``. Here the gradebook is read: full marks, zero, and
for each mistake the loss of exactly the points of the checks it should fail.
"""

from __future__ import annotations

import csv

import pytest
from graded_course import (
    MISTAKES,
    ZIP_ASSIGNMENT,
    ZIP_STUDENT,
    full_marks,
    grading_log,
    max_points,
    scores,
)
from nbgrader_helpers import EXERCISES, nbgrader, notebook_path

from pendlab_grader import ASSIGNMENTS

pytestmark = pytest.mark.slow


@pytest.fixture
def course(graded_course):
    return graded_course


def test_generated_releases_equal_the_committed_ones(course):
    for assignment in ASSIGNMENTS:
        generated = (course / "exercises" / assignment / f"{assignment}.ipynb").read_bytes()
        committed = notebook_path(EXERCISES, assignment).read_bytes()
        assert generated == committed, f"exercises/{assignment} is stale: regenerate it"
    assert {p.name for p in (course / "exercises").iterdir()} == set(ASSIGNMENTS)


def test_grading_the_class_reports_no_changed_or_unknown_cell(course):
    # No submission of the class changes a test cell, and every cell with nbgrader metadata is in
    # the gradebook, so nbgrader's OverwriteCells has nothing to report. (A test cell is released
    # without its hidden tests; the course's RepairSubmission puts them back before it.)
    log = grading_log(course)
    assert "has changed!" not in log
    assert "does not exist in the database" not in log


@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_complete_submission_gets_full_marks(course, assignment):
    assert scores(course, assignment, "perfect") == full_marks(assignment)


@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_blank_submission_gets_zero(course, assignment):
    assert scores(course, assignment, "blank") == dict.fromkeys(full_marks(assignment), 0.0)


@pytest.mark.parametrize("student", list(MISTAKES))
def test_each_mistake_loses_exactly_the_points_of_its_checks(course, student):
    assignment, _, failing = MISTAKES[student]
    expected = {
        grade_id: 0.0 if grade_id in failing else points
        for grade_id, points in full_marks(assignment).items()
    }
    assert scores(course, assignment, student) == expected


def test_submission_from_an_lms_zip_is_collected_and_graded(course):
    assert (
        course / "submitted" / ZIP_STUDENT / ZIP_ASSIGNMENT / f"{ZIP_ASSIGNMENT}.ipynb"
    ).exists()
    assert scores(course, ZIP_ASSIGNMENT, ZIP_STUDENT) == full_marks(ZIP_ASSIGNMENT)


def test_feedback_is_html_with_the_scores_and_the_check_messages(course):
    graded = [("perfect", assignment) for assignment in ASSIGNMENTS]
    graded += [(student, assignment) for student, (assignment, _, _) in MISTAKES.items()]
    for student, assignment in graded:
        html = (course / "feedback" / student / assignment / f"{assignment}.html").read_text()
        assert html.lstrip().lower().startswith("<!doctype html")
        total = sum(scores(course, assignment, student).values())
        by_hand = max_points(assignment) - sum(full_marks(assignment).values())
        if by_hand:  # nobody has graded the written answers yet: the page says so
            assert (
                f"Score so far: {total:.1f} / {max_points(assignment):.1f}; "
                f"{by_hand:.1f} points to be graded by hand"
            ) in html
            assert f"to be graded by hand, {by_hand:.1f} points" in html
            assert "Written response</a> (to be graded by hand" in html
            assert "Written response</a> (Score:" not in html
        else:
            assert f"Score: {total:.1f} / {max_points(assignment):.1f}" in html
    wrong_sign = course / "feedback" / "wrong-sign" / "02-state-feedback" / "02-state-feedback.html"
    assert "this course uses u = −Kx" in wrong_sign.read_text()


def test_export_writes_a_csv_of_every_score(course):
    with open(course / "grades.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    by_key = {
        (row["assignment"], row["student_id"]): float(row["raw_score"])
        for row in rows
        if row["status"] != "missing"
    }
    for assignment in ASSIGNMENTS:
        assert by_key[(assignment, "perfect")] == sum(full_marks(assignment).values())
        assert by_key[(assignment, "blank")] == 0.0
    assignment, _, failing = MISTAKES["preset-a-numbers"]
    lost = sum(full_marks(assignment)[grade_id] for grade_id in failing)
    assert by_key[(assignment, "preset-a-numbers")] == sum(full_marks(assignment).values()) - lost


def test_export_marks_a_missing_submission_and_dates_every_other(course):
    with open(course / "grades.csv", newline="") as handle:
        rows = {(row["assignment"], row["student_id"]): row for row in csv.DictReader(handle)}
    submitted, missing = [], []
    for (_, student), row in rows.items():
        (submitted if row["status"] != "missing" else missing).append(row)
        if student == "perfect":
            assert row["status"] in ("graded", "manual grading pending"), row
    # exercise 4 has an interpretation graded by hand; exercise 1 has none
    assert rows[("04-saturation", "perfect")]["status"] == "manual grading pending"
    assert rows[("01-nonlinear-model", "perfect")]["status"] == "graded"
    # a mistake's student handed in one assignment: the others are missing, not zero
    assert rows[("01-nonlinear-model", "wrong-sign")]["status"] == "missing"
    for row in missing:
        assert row["raw_score"] == row["score"] == row["timestamp"] == "", row
    for row in submitted:
        assert row["timestamp"], row
        assert float(row["raw_score"]) >= 0.0


def test_feedback_made_again_after_grading_by_hand_shows_the_points(course):
    # The last test of the file: it grades one student's written answer in the gradebook.
    from nbgrader.api import Gradebook

    student, assignment = "blocks-04", "04-saturation"
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gradebook:
        grade = gradebook.find_grade("interpretation", assignment, assignment, student)
        grade.manual_score = 1.5
        grade.needs_manual_grade = False
        gradebook.db.commit()
    # What `make feedback ASSIGNMENTS=04-saturation` runs, for this student.
    nbgrader(course, "generate_feedback", "--force", assignment, "--student", student)
    html = (course / "feedback" / student / assignment / f"{assignment}.html").read_text()
    total = sum(scores(course, assignment, student).values()) + 1.5
    assert f"Score: {total:.1f} / {max_points(assignment):.1f}" in html
    assert "Score: 1.5 / 2.0" in html
    assert "to be graded by hand" not in html
