"""What runs on a build: verify, simulate, tune, excite, identify, show, animate."""
