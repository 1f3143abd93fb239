"""ebus-abs bring-up and tooling: scenarios, graph runner, lockstep clock, MCAP recorder and replayer, metrics, reports, the ebus CLI."""
