"""Learning: the agent, SAC, DDPG, Q_risk and their networks, the replay buffer, offline data, the explicit updates."""
