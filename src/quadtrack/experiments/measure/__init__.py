"""What a run measured: metrics, the trial judge, the streamed log and its plots."""
