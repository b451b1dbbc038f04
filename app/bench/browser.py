"""`leglab bench --browser`: the live lab's page figures, measured in Debian's headless chromium.

The lab trains (the default task) and streams 16 worlds while a real page with software WebGL is open:
- `page_fps`: requestAnimationFrame callbacks per second over a few seconds;
- `slider_p50_ms`, `slider_p95_ms`: from the page's input event for a new `vx` to the sim thread writing it
  into its command array (the page's and the sim thread's own timestamps);
- `queue_p50_ms`, `queue_p95_ms`: the part of it a change waited in the lab's queue for the sim thread
  (the rest is chromium, the websocket and viser's callback);
- `seen_p50_ms`, `seen_p95_ms`: the same, up to this process's polling thread seeing the new command (it
  can see it late: it waits for the GIL while the sim's Python runs);
- `viewer_fps`: scene updates per second the server sent meanwhile;
- `draw_calls_per_frame`, `vertices_per_frame`: what each page frame asks of the software renderer.

The page is measured as viser serves it, with 4× multisampling; `msaa=False` measures it without, through a
chromium switch (the page cannot turn it off: viser creates the WebGL context). The software renderer is
Mesa's llvmpipe by default, SwiftShader with `webgl="swiftshader"`; `webgl_renderer` names the one chromium
actually used (it falls back to SwiftShader where EGL is missing).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from ...core.config import EnvCfg
from ...policies.ppo_cfg import PPOCfg

CHROMIUM = "/usr/bin/chromium"
BASE_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--enable-unsafe-swiftshader",  # SwiftShader's WebGL: chosen, or the fallback where EGL is missing
]
WEBGL = {
    "llvmpipe": ["--use-angle=gles-egl", "--ignore-gpu-blocklist"],
    "swiftshader": ["--use-angle=swiftshader"],
}
"""chromium's switches per software WebGL renderer: Mesa's llvmpipe through ANGLE on EGL (apt's libegl1 and
libgl1-mesa-dri; chromium blocklists it unless told), or chromium's own SwiftShader (shared/DESIGN.md).
llvmpipe drew the lab's page 1.5-2.5× as fast here; SwiftShader stays the fallback where EGL is missing."""
NO_MSAA = "--webgl-antialiasing-mode=none"
"""chromium's switch that ignores the page's request for a 4× multisampled WebGL canvas: the largest single
cost left in a software WebGL frame, which shades and resolves every sample on the CPU"""
MESA_EGL = "/usr/share/glvnd/egl_vendor.d/50_mesa.json"


def chromium_flags(webgl: str = "llvmpipe", msaa: bool = True) -> list[str]:
    """Headless chromium's switches for software WebGL with `webgl` (a key of WEBGL)."""
    if webgl not in WEBGL:
        raise ValueError(f"unknown software WebGL renderer {webgl!r}; choose one of {', '.join(WEBGL)}")
    return [*BASE_FLAGS, *WEBGL[webgl], *([] if msaa else [NO_MSAA])]


def chromium_env() -> dict[str, str]:
    """The environment chromium runs in: EGL held to Mesa's software driver, so a machine with a GPU driver
    measures the same software renderer as one without."""
    env = dict(os.environ, LIBGL_ALWAYS_SOFTWARE="1")
    if os.path.exists(MESA_EGL):
        env["__EGL_VENDOR_LIBRARY_FILENAMES"] = MESA_EGL
    return env


FLAGS = chromium_flags()
"""Debian's chromium, headless, with llvmpipe software WebGL"""
RENDERER_JS = """() => { const g = document.createElement('canvas').getContext('webgl2');
  const e = g && g.getExtension('WEBGL_debug_renderer_info');
  return g ? (e ? g.getParameter(e.UNMASKED_RENDERER_WEBGL) : g.getParameter(g.RENDERER)) : 'no WebGL 2'; }"""
"""the WebGL renderer chromium gave the page, as its driver names it"""
FPS_JS = """(ms) => new Promise(r => { let n = 0; const t0 = performance.now();
    function f() { n++; if (performance.now() - t0 < ms) requestAnimationFrame(f);
                   else r(1000 * n / (performance.now() - t0)); } requestAnimationFrame(f); })"""


DRAW_COUNTER_JS = """(() => { const c = window.__leglabDraws = {calls: 0, indices: 0};
  for (const P of [WebGLRenderingContext.prototype, WebGL2RenderingContext.prototype]) {
    const de = P.drawElements, di = P.drawElementsInstanced, da = P.drawArrays, dai = P.drawArraysInstanced;
    P.drawElements = function (m, n, t, o) { c.calls++; c.indices += n; return de.call(this, m, n, t, o); };
    P.drawElementsInstanced = function (m, n, t, o, k) { c.calls++; c.indices += n * k; return di.call(this, m, n, t, o, k); };
    P.drawArrays = function (m, f, n) { c.calls++; c.indices += n; return da.call(this, m, f, n); };
    P.drawArraysInstanced = function (m, f, n, k) { c.calls++; c.indices += n * k; return dai.call(this, m, f, n, k); };
  } })()"""
"""counts the page's WebGL draw calls and the vertices they submit (instances included), as the renderer's
cost driver: a software renderer shades every submitted vertex on the CPU"""


WARMUP_S = 8.0
"""seconds the page runs before it is measured"""
MAIN_THREAD = {
    "script": "ScriptDuration",
    "layout": "LayoutDuration",
    "style": "RecalcStyleDuration",
    "tasks": "TaskDuration",
}
"""chromium's own counters of the page's main thread: the share of wall time each took"""


def _metrics(cdp) -> dict[str, float]:
    m = {x["name"]: x["value"] for x in cdp.send("Performance.getMetrics")["metrics"]}
    return {"Timestamp": m["Timestamp"], **{k: m[v] for k, v in MAIN_THREAD.items()}}


def control_row(page, label: str):
    """The row of the viser control labelled `label` (found through its <label>)."""
    for lab in page.locator("label", has_text=label).all():
        if lab.inner_text().strip() == label:
            return lab.locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
    raise RuntimeError(f"the page has no control labelled {label!r}")


def number_input(page, label: str):
    """The number box beside a viser slider."""
    return control_row(page, label).locator("input:not([type=checkbox])").last


def reaches_vx(lab, world: int, value: float, timeout: float) -> bool:
    """Poll the sim until `world` is commanded vx = `value`; False after `timeout` seconds."""
    deadline = time.perf_counter() + timeout
    while abs(float(lab.env.command.cmd[world, 0]) - value) > 1e-3:
        if time.perf_counter() > deadline:
            return False
        time.sleep(0.0005)
    return True


TYPED_JS = """() => { if (!window.__leglabTyped) { window.__leglabTyped = {t: 0};
  document.addEventListener('input', () => { window.__leglabTyped.t = performance.timeOrigin + performance.now(); }, true); } }"""
"""stamps, in the page, when an input last changed (epoch ms): where a person's edit begins"""


def timed_vx_change(box, lab, world: int, value: float, timeout: float = 10.0) -> tuple[float, float, float]:
    """Type `value` into the page's vx box and press Enter; seconds from the page's input event until the sim
    thread applied it, of them in the lab's queue, and until this thread saw it.

    The clock starts at the page's own input event (the page sends a number as soon as it is typed, Enter
    or not), not at playwright's call: `fill` first waits for the box to hold still over two page frames.
    The first two end at the sim thread's own timestamp; the polling thread can see the command late, when
    the sim's Python holds the GIL.
    """
    box.page.evaluate(TYPED_JS)
    box.fill(str(value))
    box.press("Enter")
    if not reaches_vx(lab, world, value, timeout):
        raise RuntimeError(f"vx={value} never reached the sim")
    epoch = time.time() - time.perf_counter()  # perf_counter → epoch seconds, as the page's clock reads
    seen = time.time()
    typed = box.page.evaluate("() => window.__leglabTyped.t") / 1e3
    deadline = time.perf_counter() + 1.0  # the sim writes the command a moment before it logs the change
    while time.perf_counter() < deadline:
        for ch in reversed(lab.applied):
            if ch.label == "vx" and abs(ch.value - value) < 1e-6 and ch.queued_at + epoch >= typed - 0.005:
                return ch.applied_at + epoch - typed, ch.applied_at - ch.queued_at, seen - typed
        time.sleep(0.001)
    raise RuntimeError(f"vx={value} reached the sim, but the lab logged no such change")


def overview_camera(page, viewer, timeout: float = 10.0) -> None:
    """Stop following a world and look at all shown worlds from above and behind (a fixed view).

    A followed world walks past the others, and the number of robots in view (so the page's work) would
    change from run to run.
    """
    control_row(page, "camera follow").locator("input[type=checkbox]").uncheck()
    deadline = time.perf_counter() + timeout
    while any(st.follow for st in list(viewer.clients.values())):
        if time.perf_counter() > deadline:
            raise RuntimeError("the page's camera follow never turned off")
        time.sleep(0.01)
    half = float(np.abs(viewer.offsets[:, :2]).max())
    for client in viewer.server.get_clients().values():
        client.camera.position = (-half - 3.0, -half - 3.0, half + 2.5)  # before look_at: it moves look_at
        client.camera.look_at = (0.0, 0.0, 0.0)


def steer_first(box, lab, world: int, value: float = 0.0, tries: int = 3) -> None:
    """Set `vx` once, untimed, so that `world` is held: its command no longer resamples.

    A resample of an unsteered world refreshes the page's box; one that lands between typing and Enter
    replaces the typed text (viser re-renders the control), and that change is lost. A person sees it and
    types again; so does this, at most `tries` times. A world already drawn at `value` shows it in the box,
    and typing what the box shows changes nothing (viser sends no update): it steps aside first.
    """
    for _ in range(tries):
        if abs(float(lab.env.command.cmd[world, 0]) - value) < 1e-3:
            aside = round(value + 0.1, 3)
            box.fill(str(aside))
            box.press("Enter")
            reaches_vx(lab, world, aside, 3.0)
        box.fill(str(value))
        box.press("Enter")
        if reaches_vx(lab, world, value, 3.0) and lab.env.command.held[world]:
            return
    raise RuntimeError(f"vx={value} never reached the sim in {tries} tries")


def browser_bench(
    cfg: EnvCfg,
    shown: int = 16,
    seconds: float = 5.0,
    changes: int = 20,
    run_dir: Path | None = None,
    fixed_dpr: float | None = None,
    msaa: bool = True,
    webgl: str = "llvmpipe",
    ppo: PPOCfg | None = None,
) -> dict:
    """Page figures while the lab trains `cfg` (with `ppo`'s policy family), or while it plays `run_dir` (only
    the shown worlds simulated). A policy family other than the MLP is measured, then the MLP on the same
    task: `mlp_page_fps`, `mlp_slider_p50_ms`, … and the ratios `page_fps_ratio`, `slider_p50_ratio`."""
    args = (shown, seconds, changes, run_dir, fixed_dpr, msaa, webgl)
    res = _page_figures(cfg, ppo, *args)
    if ppo is None or ppo.policy == "mlp" or run_dir is not None:
        return res
    mlp = _page_figures(cfg, PPOCfg(), *args)
    res["policy"] = ppo.policy
    res |= {f"mlp_{k}": mlp[k] for k in ("page_fps", "viewer_fps", "slider_p50_ms", "slider_p95_ms")}
    res["page_fps_ratio"] = res["page_fps"] / mlp["page_fps"]
    res["viewer_fps_ratio"] = res["viewer_fps"] / mlp["viewer_fps"]  # new poses sent: is the page live
    res["slider_p50_ratio"] = res["slider_p50_ms"] / mlp["slider_p50_ms"]
    res["slider_p95_ratio"] = res["slider_p95_ms"] / mlp["slider_p95_ms"]
    return res


def _page_figures(
    cfg: EnvCfg,
    ppo: PPOCfg | None,
    shown: int,
    seconds: float,
    changes: int,
    run_dir: Path | None,
    fixed_dpr: float | None,
    msaa: bool,
    webgl: str,
) -> dict:
    if changes < 1:
        raise ValueError(
            f"--changes must be at least 1 (the slider latency needs a change to time), got {changes}"
        )
    flags = chromium_flags(webgl, msaa)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as e:
        raise RuntimeError("bench --browser needs playwright (pip install playwright)") from e
    if not os.path.exists(CHROMIUM):
        raise RuntimeError(f"bench --browser needs Debian's chromium at {CHROMIUM} (apt install chromium)")
    from ..lab.live import Lab
    from ..lab.viewer import Viewer, free_port

    with tempfile.TemporaryDirectory() as d, sync_playwright() as p:
        if run_dir is not None:
            lab = Lab(Path(run_dir).parent, run_dir=Path(run_dir), num_shown=shown, record=False)
        else:
            lab = Lab(Path(d), train_cfg=cfg, num_shown=shown, record=False, ppo=ppo)
        viewer = Viewer(lab, port=free_port())
        lab.start()
        viewer.start()
        browser = p.chromium.launch(executable_path=CHROMIUM, args=flags, env=chromium_env())
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.add_init_script(DRAW_COUNTER_JS)
            # viser's own render-scale option: ?fixedDpr=0.5 draws the 3D view at half resolution
            page.goto(viewer.url + (f"/?fixedDpr={fixed_dpr}" if fixed_dpr else ""))
            page.wait_for_selector("canvas", timeout=120_000)
            page.get_by_text("vx actual").wait_for(timeout=120_000)
            renderer = page.evaluate(RENDERER_JS)
            overview_camera(page, viewer)
            # past the first PPO iteration, and long enough for viser's adaptive render scale to settle
            # (it steps once per 2.5 s of slow frames, down to 0.75× the device pixel ratio)
            time.sleep(WARMUP_S)
            if run_dir is None:
                settle_training(lab)
            f0, t0 = viewer.frames_shown, time.perf_counter()
            page.evaluate("() => { __leglabDraws.calls = 0; __leglabDraws.indices = 0; }")
            cdp = page.context.new_cdp_session(page)
            cdp.send("Performance.enable")
            m0 = _metrics(cdp)
            page_fps = float(page.evaluate(FPS_JS, int(seconds * 1000)))
            m1 = _metrics(cdp)
            draws = page.evaluate("() => __leglabDraws")
            busy = {k: (m1[k] - m0[k]) / (m1["Timestamp"] - m0["Timestamp"]) for k in MAIN_THREAD}
            frames = max(page_fps * seconds, 1.0)
            viewer_fps = (viewer.frames_shown - f0) / (time.perf_counter() - t0)
            box, world = number_input(page, "vx"), int(lab.worlds[0])
            steer_first(box, lab, world)
            rng = np.random.default_rng(0)
            timed = []
            for v in np.round(rng.uniform(-0.9, 0.9, changes), 2):
                timed.append(timed_vx_change(box, lab, world, float(v)))
                time.sleep(0.1)
            drive = drive_check(page, lab, world) if run_dir is not None else {}
        finally:
            browser.close()
            viewer.stop()
            lab.shutdown()
    ms, queued, seen = 1e3 * np.array(timed).T
    return {
        "mode": "play" if run_dir is not None else "train",
        "fixed_dpr": fixed_dpr,
        "webgl": webgl,
        "webgl_renderer": renderer,
        "chromium_flags": flags,
        "camera": "overview of all shown worlds",
        "shown": shown,
        "num_envs": cfg.num_envs,
        "page_fps": page_fps,
        "viewer_fps": viewer_fps,
        **{f"main_{k}": v for k, v in busy.items()},
        "draw_calls_per_frame": draws["calls"] / frames,
        "vertices_per_frame": draws["indices"] / frames,
        "slider_p50_ms": float(np.percentile(ms, 50)),
        "slider_p95_ms": float(np.percentile(ms, 95)),
        "slider_changes": changes,
        "queue_p50_ms": float(np.percentile(queued, 50)),
        "queue_p95_ms": float(np.percentile(queued, 95)),
        "seen_p50_ms": float(np.percentile(seen, 50)),
        "seen_p95_ms": float(np.percentile(seen, 95)),
    } | drive


def settle_training(lab, iterations: int = 2, timeout_s: float = 600.0) -> None:
    """Wait past the lab's first `iterations` updates and until the page's play-out has fallen as far behind
    as those updates took (it falls behind at half speed): a policy whose update takes seconds is then
    measured as it trains for hours, not in its first minute."""
    deadline = time.perf_counter() + timeout_s
    while lab.train_stats is None or lab.train_stats.iteration < iterations:
        if time.perf_counter() > deadline:
            raise RuntimeError(
                f"the lab did not finish {iterations} training iterations in {timeout_s:.0f} s"
            )
        time.sleep(0.2)
    time.sleep(2 * lab.buffer.lag())


def drive_check(page, lab, world: int, hold_s: float = 3.0, within_s: float = 3.0) -> dict:
    """Hold W for `hold_s` in the page, then let go: the world's measured vx at the end of the hold, and how
    long after the release it fell under 0.1 m/s (None: not within `within_s`). vx is the trunk's velocimeter,
    averaged over 0.2 s of wall clock sampled at 50 Hz."""
    lab.env.command.apply(np.array([world]), "vx", 0.0)  # start from a standstill command
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    time.sleep(2.0)
    recent: list[float] = []

    def vx_now() -> float:
        recent.append(float(lab.env.base_lin_vel[world, 0]))
        del recent[:-10]
        return float(np.mean(recent))

    page.keyboard.down("w")
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < hold_s:
        vx_hold = vx_now()
        time.sleep(0.02)
    cmd_hold = float(lab.env.command.cmd[world, 0])
    page.keyboard.up("w")
    t1, stop = time.perf_counter(), None
    while time.perf_counter() - t1 < within_s + 2.0:
        if vx_now() < 0.1:
            stop = time.perf_counter() - t1
            break
        time.sleep(0.02)
    return {"drive_vx_after_hold": vx_hold, "drive_cmd_after_hold": cmd_hold, "drive_stop_s": stop}


def print_browser_bench(res: dict) -> None:
    print(
        f"page ({res['mode']}): {res['page_fps']:.1f} fps with {res['shown']} robots ({res['webgl_renderer']}), server "
        f"{res['viewer_fps']:.1f} scene updates/s; vx slider → sim p50 {res['slider_p50_ms']:.0f} ms, "
        f"p95 {res['slider_p95_ms']:.0f} ms (of it in the lab's queue: p50 {res['queue_p50_ms']:.0f} ms, "
        f"p95 {res['queue_p95_ms']:.0f} ms)"
    )
    if "mlp_page_fps" in res:
        print(
            f"beside the MLP: {res['mlp_page_fps']:.1f} fps, slider p50 {res['mlp_slider_p50_ms']:.0f} ms; "
            f"{res['policy']} keeps {res['page_fps_ratio']:.2f} × its frame rate and "
            f"{res['slider_p50_ratio']:.2f} × its slider latency (p95 {res['slider_p95_ratio']:.2f} ×); the server"
            f" sent {res['viewer_fps_ratio']:.2f} × the MLP's scene updates ({res['mlp_viewer_fps']:.1f}/s)"
        )
    if "drive_vx_after_hold" in res:
        stop = res["drive_stop_s"]
        print(
            f"holding W 3 s: vx actual {res['drive_vx_after_hold']:.2f} m/s (command {res['drive_cmd_after_hold']:.2f});"
            f" after the release it fell under 0.1 m/s in {'never' if stop is None else f'{stop:.1f} s'}"
        )
