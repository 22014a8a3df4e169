// Paces viser's 3D view while it is embedded in the tablet page. The frame shares the page's
// main thread, and a view drawn at full rate in software GL starved the page's touch handling
// and its dead-man heartbeats (PROTOCOL.md, "The page"). Loaded first in viser's page (before
// its scripts), this wraps requestAnimationFrame: callbacks run at most `window.mtrcPace.fps`
// times per second (URL parameter `fps`, default 15), and not at all while
// `window.mtrcPace.paused` is set (the tablet page sets both). The view alone in its own tab
// runs as viser made it.
(() => {
  if (window.parent === window) return;
  const fps = Number(new URLSearchParams(location.search).get("fps")) || 15;
  const pace = { fps, paused: false };
  window.mtrcPace = pace;
  const nativeRaf = window.requestAnimationFrame.bind(window);
  let queue = new Map();
  let nextId = 1;
  let last = -Infinity;
  let pending = false;
  function pump(now) {
    if (pace.paused || now - last < 1000 / pace.fps - 1) { nativeRaf(pump); return; }
    pending = false;
    last = now;
    const due = queue;
    queue = new Map();
    for (const callback of due.values()) {
      try { callback(now); } catch (error) { setTimeout(() => { throw error; }); }
    }
  }
  window.requestAnimationFrame = (callback) => {
    const id = nextId++;
    queue.set(id, callback);
    if (!pending) { pending = true; nativeRaf(pump); }
    return id;
  };
  window.cancelAnimationFrame = (id) => { queue.delete(id); };
})();
