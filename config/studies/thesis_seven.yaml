# `make study`: seven simulated subjects doing the thesis's two experiments (chapter 6) on the
# in-process runner. Simulated subjects are a test instrument for the analyses and for
# planning an experiment, not evidence about people.
name: thesis_seven
seed: 2024
subjects: 7
experiments:
  # Obstacle on a line: ten trials each (first five vs last five), the push learnt trial
  # by trial; the run lasts long enough for the return after the release.
  - {kind: obstacle_learning, scenario: scooter_learning_line.yaml, trials: 10}
  # Hidden paths: the bundled four directions x three trials, with each subject's learnt
  # push and drop point.
  - {kind: hidden_paths, scenarios: scooter_hidden_paths, duration_s: 16.0}
