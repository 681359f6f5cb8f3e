"""The grasp controller (backend-agnostic) and the twin episode that runs it with the paper's checks."""

# The policy every command uses unless told otherwise. The rule in docs/controller.md ("The default policy",
# experiments/default_rule.toml) picks v2f:p20+fast; it becomes the default once the whole suite has run on it.
DEFAULT_POLICY = "v2f"
