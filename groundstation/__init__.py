"""The operator's and experimenter's side: scenarios, metrics, plots, the `gcs` command."""
