"""rtcjax.search: batched-propagation tree search (thesis ch. 3)."""
