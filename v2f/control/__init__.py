"""The grasp controller (backend-agnostic) and the twin episode that runs it with the paper's checks."""

# The policy every command uses unless told otherwise, chosen by the rule in docs/controller.md ("The default
# policy", experiments/default_rule.toml) and confirmed at an unused seed (experiments/default_confirm.toml).
DEFAULT_POLICY = "v2f"
