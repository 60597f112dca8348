"""Trial tools: the recorder node, the takeoff trial runner and bag analysis."""
