"""The node graph: the agent node, the graph's processes and settings, the launcher, the recorder, the trigger."""
