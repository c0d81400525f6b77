"""Exercise 2's slice of the grader: its ``spec``, ``checks``, ``answers`` and ``public`` cases."""
