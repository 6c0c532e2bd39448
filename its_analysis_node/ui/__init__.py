"""The interaction page and its bridge: the running system over the Foxglove WebSocket protocol
(`bridge`), what the bridge decides about browser input (`relay`), the page itself (`web/`)."""
