"""Entry module for LeRobot's plugin discovery: importing it registers everything lerobot-skelwam provides."""

import lerobot_skelwam

lerobot_skelwam.register()
