"""Offline outputs: headless render, the self-contained HTML export, reports."""
