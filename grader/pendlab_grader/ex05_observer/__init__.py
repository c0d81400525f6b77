"""Exercise 5's slice of the grader: its ``spec``, ``checks``, ``answers`` and ``public`` cases."""
