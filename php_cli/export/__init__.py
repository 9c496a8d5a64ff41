"""Pictures and exports of frames: top-down scene drawings and the `php view` composition."""
