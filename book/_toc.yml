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
      - file: digital_controller
      - file: discrete_estimation
      - file: swinging_up
      - file: exercises/index
        sections:
          - file: exercises/01-nonlinear-model
          - file: exercises/02-state-feedback
          - file: exercises/03-feedback-on-nonlinear
          - file: exercises/04-saturation
          - file: exercises/05-observer
          - file: exercises/06-output-feedback
          - file: exercises/07-sampled-control
          - file: exercises/08-swing-up
  - caption: Instructors' guide
    chapters:
      - file: instructors
  - caption: Appendices
    chapters:
      - file: appendices/matlab
      - file: appendices/api
      - file: appendices/references
