"""Sound figures of the closed loop: an interval abstraction over boxes of the state space."""
