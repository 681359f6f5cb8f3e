"""The grasp controller (backend-agnostic) and the twin episode that runs it with the paper's checks."""

# The policy every command uses unless told otherwise: the rule in docs/controller.md ("The default policy",
# experiments/default_rule.toml) picked it on the repo's seeds, and one campaign at an unused seed confirmed it.
DEFAULT_POLICY = "v2f:p20+fast"
