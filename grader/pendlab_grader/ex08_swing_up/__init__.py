"""Exercise 8's slice of the grader: its ``spec``, ``checks``, ``answers`` and ``public`` cases."""
