"""Live streaming of the tracked pose to other applications (the VMC protocol: :mod:`animacy.stream.live`)."""
