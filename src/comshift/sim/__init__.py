"""Plants (reference rigid body, MuJoCo), the true state, sensors and the closed-loop runner."""
