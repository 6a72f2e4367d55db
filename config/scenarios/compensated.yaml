# Scenario 'compensated' (paper Figs. 7-11) = uncertain.yaml + this file: the neural reference
# compensator runs in front of the unchanged sealed controller and learns online.
compensator:
  ros__parameters:
    mode: 'learn'
