"""Plants (the reference rigid-body model), actuators, contact and the closed-loop runner."""
