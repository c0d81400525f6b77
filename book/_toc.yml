# Table of contents of the pendlab course book; every page of book/ must appear here.
format: jb-book
root: intro
parts:
  - caption: Front matter
    chapters:
      - file: preface
  - caption: The course
    numbered: true
    chapters:
      - file: system
      - file: equations
      - file: linearisation
      - file: simulation
      - file: feedback
      - file: saturation
      - file: observers
      - file: sampling
  - caption: Appendices
    chapters:
      - file: appendices/api
