"""Serving a class: the caps of a shared host and the training slots its sessions share."""
