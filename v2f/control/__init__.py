"""The grasp controller (backend-agnostic) and the twin episode that runs it with the paper's checks."""
