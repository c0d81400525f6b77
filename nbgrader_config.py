"""nbgrader configuration of the pendlab course; run nbgrader from this directory.

The instructor's notebooks (solutions and hidden tests) are the nbgrader *source* in
``solutions/``; ``nbgrader generate_assignment`` writes the student versions to ``exercises/``,
which is committed. Submissions, the gradebook and feedback stay local (see ``.gitignore``).
"""

import os

c = get_config()  # noqa: F821 — provided by nbgrader when it loads this file

c.CourseDirectory.course_id = "pendlab"
# The folder of this file, as an absolute path (nbgrader warns at every step about a relative one).
c.CourseDirectory.root = os.path.dirname(os.path.abspath(__file__))
c.CourseDirectory.source_directory = "solutions"
c.CourseDirectory.release_directory = "exercises"

# A solution notebook runs in well under 30 s; a submission that hangs must not stop the batch.
c.ExecutePreprocessor.timeout = 120

# Honest scores: `nbgrader autograde` runs no submission code in a Jupyter kernel. The answer
# cells run in a confined child process and each test cell's score is the verdict of its check
# from pendlab_grader, computed outside it (see grader/pendlab_grader/autograde.py and the README).
# Nothing of a submission runs in the instructor's browser either: the autograded notebook keeps
# only outputs and Markdown that show, and the feedback and the Formgrader (which reads this
# file) render sanitised HTML (c.HTMLExporter.sanitize_html and the course's clean_html).
# nbgrader reads a configuration file that raises as if it were empty, and would then grade in
# a plain kernel: a SystemExit is the one error it does not swallow, so it stops here instead.
try:
    from pendlab_grader.autograde import configure

    configure(c)
except Exception as error:
    raise SystemExit(
        f"nbgrader_config.py: pendlab's sandboxed grader could not be installed ({error!r}); "
        "nbgrader would run the submissions in a plain kernel, so it stops here. Install the "
        "grader (make, or pip install -e . -e ./grader) in the environment nbgrader runs in."
    ) from error
c.SandboxedGrade.cell_timeout = 60  # seconds per answer cell
c.SandboxedGrade.call_timeout = 30  # seconds per call of a student's function
c.SandboxedGrade.notebook_timeout = 300  # seconds for all of a notebook: cells, replays, checks

# zip_collect: downloads from a learning platform are filed through the course's roster
# (roster.csv, made by `make roster`): Canvas's "<slug>[_LATE]_<user id>_<attachment>_<file>"
# by the Canvas user id, the latest upload winning; Moodle's folders
# "<Full Name>_<participant>_assignsubmission_file_/<file>" by the full name. Any other file
# is named "<student>_<anything>_<assignment id>.ipynb", the student an nbgrader id or a login
# (see grader/pendlab_grader/lms_collect.py). A file that names no student of the roster is
# listed in the log and not collected.
c.ZipCollectApp.collector_plugin = "pendlab_grader.lms_collect.LmsFileCollector"
c.FileNameCollectorPlugin.named_regexp = (
    r".*/(?P<student_id>[A-Za-z0-9.@-]+)_(?:.*_)?(?P<file_id>\d\d-[a-z-]+\.ipynb)$"
)
