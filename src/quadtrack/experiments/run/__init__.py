"""One run: its typed configuration, the scenarios, the controller stack and the loops that run it.

`config` (RunConfig), `scenarios`, `controller_stack` (the one place the controller is built),
`controller_scaling` (gains derived from the robot), `dynamic_run` (full dynamics), `kinematic_run`
(the kinematic world), `walk_run` (locomotion alone) and `run_scenario` (a run's outputs).
"""
