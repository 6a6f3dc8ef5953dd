"""The offline closed loop (and the batch simulator) above the plant, the law and the reference."""
