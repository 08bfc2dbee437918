"""Looking inside: the non-finite dump of a failed run and the robot check."""
