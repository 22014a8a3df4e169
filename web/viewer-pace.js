// Lets the tablet page pause viser's 3D view while it is embedded. The frame shares the page's
// main thread, and with software GL a frame of the view took 0.3 s and more of it, which
// starved the page's touch handling and its dead-man heartbeats (docs/protocol.md "The page").
// Loaded first in viser's page (before its scripts), this wraps requestAnimationFrame: while
// `window.mtrcPace.paused` is true (the tablet page sets it while the interlock is held),
// animation-frame callbacks wait (those asked for before the pause too), and run on the first
// frame after it turns false. Otherwise they run as the browser schedules them. The view alone in its own tab is not wrapped.
(() => {
  if (window.parent === window) return;
  const nativeRaf = window.requestAnimationFrame.bind(window);
  const nativeCancel = window.cancelAnimationFrame.bind(window);
  const waiting = new Map(); // negative ids: callbacks held while paused
  let nextId = 1;
  let paused = false;
  const pace = {
    get paused() { return paused; },
    set paused(value) {
      paused = Boolean(value);
      if (paused || waiting.size === 0) return;
      const due = [...waiting.values()];
      waiting.clear();
      nativeRaf((now) => {
        for (const callback of due) {
          try { callback(now); } catch (error) { setTimeout(() => { throw error; }); }
        }
      });
    },
  };
  window.mtrcPace = pace;
  const hold = (callback) => {
    const id = -nextId++;
    waiting.set(id, callback);
    return id;
  };
  // A frame asked for before the pause does not draw either: its callback waits too.
  window.requestAnimationFrame = (callback) => {
    if (paused) return hold(callback);
    return nativeRaf((now) => { if (paused) hold(callback); else callback(now); });
  };
  window.cancelAnimationFrame = (id) => {
    if (id < 0) waiting.delete(id);
    else nativeCancel(id);
  };
})();
