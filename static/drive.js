// leglab: drive the page's selected world from the keyboard or a gamepad read in this browser.
//
// The lab serves this file into each page (app/lab/viewer.py). It writes JSON messages into the lab's
// hidden "drive" field, which sends them to the server like any other control: the server clamps them,
// ramps the command (core/commands.py VelocityCommand.drive) and refuses them on a view-only page.
// Keys act only while the page has focus and no text field is being typed in.
//   W/S forward/back, A/D sideways, Q/E yaw; 1-9 pick a gait; space toggles Pause.
//   Gamepad (standard mapping): left stick vx/vy, right stick yaw; buttons A, B, X, Y, LB, RB pick
//   gaits 1-6; Start toggles Pause.
(function () {
  if (window.leglabDrive) return;
  const HEARTBEAT_MS = 500; // a held stick is repeated this often; the server lets go after 1.5 s of silence
  const POLL_MS = 50;
  const DEADZONE = 0.12;
  const AXIS_KEYS = {
    KeyW: [0, 1], KeyS: [0, -1], KeyA: [1, 1], KeyD: [1, -1], KeyQ: [2, 1], KeyE: [2, -1],
  };
  const held = new Set();
  const state = { seq: 0, sent: "0,0,0", lastSent: 0, padButtons: [], messages: 0 };
  window.leglabDrive = state;

  function isTyping(el) {
    if (!el) return false;
    const tag = (el.tagName || "").toLowerCase();
    return tag === "input" || tag === "textarea" || tag === "select" || el.isContentEditable;
  }

  function labelled(text) {
    // the row of the control whose label reads `text` (viser draws a label and its input side by side)
    for (const el of document.querySelectorAll("p, span, label, div")) {
      if (el.childElementCount === 0 && el.textContent.trim() === text) {
        let row = el;
        for (let i = 0; i < 6 && row; i++) {
          row = row.parentElement;
          if (row && row.querySelector("input")) return row;
        }
      }
    }
    return null;
  }

  let field = null;
  function driveInput() {
    if (field && field.isConnected) return field;
    const row = labelled("drive");
    if (!row) return null;
    row.style.display = "none"; // the page's controls are the sliders; this field is only the channel
    field = row.querySelector("input");
    return field;
  }

  function send(msg) {
    const input = driveInput();
    if (!input) return;
    state.seq += 1;
    msg.seq = state.seq;
    // React owns the field's value: set it the way a keystroke would, then announce the change
    const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    setter.call(input, JSON.stringify(msg));
    input.dispatchEvent(new Event("input", { bubbles: true }));
    state.messages += 1;
  }

  function togglePause() {
    const row = labelled("Pause");
    const box = row && row.querySelector("input[type=checkbox]");
    if (box) box.click();
  }

  function keyStick() {
    const v = [0, 0, 0];
    for (const code of held) {
      const [axis, sign] = AXIS_KEYS[code];
      v[axis] += sign;
    }
    return v.map((x) => Math.max(-1, Math.min(1, x)));
  }

  function padStick(pad) {
    const ax = (i) => {
      const x = pad.axes[i] || 0;
      return Math.abs(x) < DEADZONE ? 0 : x;
    };
    // screen axes point right and down; the robot's vy and yaw are positive to its left
    const round = (x) => Math.round(x * 20) / 20;
    return [round(-ax(1)), round(-ax(0)), round(-ax(2))];
  }

  function firstPad() {
    if (!navigator.getGamepads) return null;
    for (const p of navigator.getGamepads()) if (p && p.connected) return p;
    return null;
  }

  let lookedAt = 0;
  function tick() {
    const now = Date.now();
    if (!(field && field.isConnected) && now - lookedAt > 1000) {
      lookedAt = now; // hide the channel's row as soon as the panel has it (a page scan at most each 1 s)
      driveInput();
    }
    const pad = firstPad();
    let v = keyStick();
    if (pad) {
      if (!v.some((x) => x !== 0)) v = padStick(pad);
      pad.buttons.forEach((b, i) => {
        const was = state.padButtons[i] || false;
        const now = !!(b && b.pressed);
        if (now && !was) {
          if (i < 6) send({ gait: i + 1 });
          else if (i === 9) togglePause();
        }
        state.padButtons[i] = now;
      });
    }
    const key = v.join(",");
    const moving = v.some((x) => x !== 0);
    if (key !== state.sent || (moving && now - state.lastSent > HEARTBEAT_MS)) {
      send({ v: v });
      state.sent = key;
      state.lastSent = now;
    }
  }

  window.addEventListener(
    "keydown",
    (e) => {
      if (isTyping(e.target) || e.ctrlKey || e.metaKey || e.altKey) return;
      let used = true;
      if (e.code in AXIS_KEYS) held.add(e.code);
      else if (/^Digit[1-9]$/.test(e.code)) {
        if (!e.repeat) send({ gait: Number(e.code.slice(5)) });
      } else if (e.code === "Space") {
        if (!e.repeat) togglePause();
      } else used = false;
      if (used) {
        // the camera's own WASD keys must not move it while the keys drive the robot
        e.preventDefault();
        e.stopImmediatePropagation();
        tick();
      }
    },
    true,
  );
  window.addEventListener(
    "keyup",
    (e) => {
      if (held.delete(e.code)) {
        e.stopImmediatePropagation();
        tick();
      }
    },
    true,
  );
  window.addEventListener("blur", () => {
    held.clear();
    tick();
  });
  setInterval(tick, POLL_MS);
})();
