"""Files in and out: reading untrusted files, staging outputs, encoding images and animations."""
