"""Pictures: offscreen renders of a model, tracking videos and plots."""
