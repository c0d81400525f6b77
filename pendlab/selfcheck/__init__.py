"""The student's self-checks: what a test cell of an exercise notebook runs in the student's kernel.

It holds no answer: a self-check compares with the expected values recorded for the public
cases when the course was released, or with properties that need no answer. The grade itself is
computed by the course's grader, which students never install.
"""
