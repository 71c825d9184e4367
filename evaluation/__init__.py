"""Evaluation and offline tools: the mission monitor, log reading, metrics, plots, model
identification, run folders and synthetic inputs for benchmarks. No online process imports it."""
