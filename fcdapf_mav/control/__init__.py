"""The emulated autopilot's inner loops: cascaded position/velocity/attitude/rate control and mixing."""
