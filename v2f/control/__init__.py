"""The grasp controller (backend-agnostic) and the twin episode that runs it with the paper's checks."""

# The policy every command uses unless told otherwise: the rule in docs/controller.md ("The default policy",
# experiments/default_rule.toml and default_rule_b.toml, `v2f pick-default`) picked it at two seeds nothing was tuned
# on, the worst seed's damage deciding.
DEFAULT_POLICY = "v2f-probe:p20+fast"
# The cycle, in order, from perception to the arm home again: each a mark of the controller's log (the re-scan after
# "ready" overlaps the next fruit's cycle and is not one of them). Here, so that reports read it without the model.
CYCLE_PHASES = ("perceive", "predict", "approach", "close", "lift", "transport", "place", "release", "retreat", "home")
