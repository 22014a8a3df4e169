// The screen's physical scale in CSS px per mm, calibrated by matching a bank card (ISO/IEC
// 7810 ID-1, 85.60 mm wide) on screen, kept in localStorage. Without calibration: the CSS
// reference of 96 px per inch.

import { onPress } from "./press.js";

export const CARD_MM = 85.6;
export const DEFAULT_PX_PER_MM = 96 / 25.4;
const KEY = "mtrc.px_per_mm";

export function loadPxPerMm() {
  try {
    const v = parseFloat(localStorage.getItem(KEY));
    if (Number.isFinite(v) && v >= 0.5 && v <= 100) return v;
  } catch { /* storage blocked */ }
  return DEFAULT_PX_PER_MM;
}

export function savePxPerMm(value) {
  try {
    if (value === null) localStorage.removeItem(KEY);
    else localStorage.setItem(KEY, String(value));
  } catch { /* storage blocked */ }
}

/**
 * Wire the calibration dialog; `changed(pxPerMm)` is called when the user is done.
 */
export function setupCalibration(dialog, openButton, changed) {
  const card = dialog.querySelector("#card");
  const slider = dialog.querySelector("#card-width");
  const readout = dialog.querySelector("#card-scale");
  const show = (px) => {
    card.style.width = `${px}px`;
    readout.textContent = `${(px / CARD_MM).toFixed(3)} px/mm`;
  };
  onPress(openButton, () => {
    const px = Math.round(loadPxPerMm() * CARD_MM);
    slider.max = String(Math.max(400, Math.floor(window.innerWidth * 0.9)));
    slider.value = String(px);
    show(px);
    dialog.showModal();
  });
  slider.addEventListener("input", () => show(Number(slider.value)));
  onPress(dialog.querySelector("#calibrate-reset"), () => {
    const px = Math.round(DEFAULT_PX_PER_MM * CARD_MM);
    slider.value = String(px);
    show(px);
  });
  onPress(dialog.querySelector("#calibrate-done"), () => {
    const value = Number(slider.value) / CARD_MM;
    savePxPerMm(value);
    dialog.close();
    changed(value);
  });
}
