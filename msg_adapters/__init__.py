"""msg_adapters."""
