"""Live viewing: a Foxglove WebSocket server fed by the graph (`ebus run --live`, `ebus live`)."""
