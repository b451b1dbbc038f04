"""Who may change what: a lab bound beyond loopback lets pages watch, and only a page with the token steer.

The token is typed into the page's `token` field rather than carried in the URL: viser's client opens its
websocket without the page's query string and its server exposes no handshake hook, so a URL token could
not be checked on the server. Every change is checked on the server (`Viewer.send`), so a page that
re-enables a greyed control, or a client that crafts its own messages, changes nothing without rights.
"""

from __future__ import annotations

import ipaddress
import secrets
import socket
from dataclasses import dataclass

LOOPBACK_NAMES = ("localhost", "ip6-localhost")


def is_loopback(host: str) -> bool:
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        try:
            return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
        except (OSError, ValueError):
            return False


@dataclass(frozen=True)
class Access:
    view_only: bool = False
    """no page may change commands, checkpoints or the run; the server refuses such changes"""
    token: str | None = None
    """pages must type this into their `token` field before they may change anything (None: all may)"""

    @staticmethod
    def for_host(host: str, view_only: bool = False, token: str | None = None) -> Access:
        """Loopback: every page may steer unless told otherwise. Beyond it: a token, generated if none given."""
        if token is not None and not token.strip():
            raise ValueError("--token must not be empty")
        if not view_only and token is None and not is_loopback(host):
            token = secrets.token_urlsafe(12)
        return Access(view_only, token)

    def initially_allowed(self) -> bool:
        return not self.view_only and self.token is None

    def accepts(self, typed: object) -> bool:
        return (
            not self.view_only
            and self.token is not None
            and isinstance(typed, str)
            and len(typed) <= 256
            and secrets.compare_digest(typed.encode(), self.token.encode())
        )

    def banner(self, host: str) -> str | None:
        """The line `serve` prints about who may change what (None: loopback, everyone)."""
        if self.view_only:
            return "view only: every page can watch, none can change commands, checkpoints or the run"
        if self.token is not None:
            where = "" if is_loopback(host) else f"warning: serving beyond this machine on {host}; "
            return (
                f"{where}pages can watch; to change anything a page types this token into its `token` field: "
                f"{self.token}"
            )
        return None
