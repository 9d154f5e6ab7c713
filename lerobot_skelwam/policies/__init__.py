"""LeRobot policies of lerobot-skelwam."""
