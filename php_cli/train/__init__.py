"""Training the PHP network: data in memory (``data``), the loop and its run folder (``loop``)."""
