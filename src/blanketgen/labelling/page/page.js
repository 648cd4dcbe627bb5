"use strict";
// The correction page: shows one frame and its keypoints, posts each drag, toggle and undo to the
// server (blanketgen.labelling.serve), and draws what the server answers (what is on disk).

const $ = (id) => document.getElementById(id);
const SVG = "http://www.w3.org/2000/svg";
let info = null;      // /api/info: frames, width, height, joints, skeleton, threshold
let pts = null;       // the shown frame's keypoints: xy, confidence, source, hidden, progress
let frame = 0;        // the frame shown (or being fetched)
let selected = null;  // the joint picked in the table or on the image
let drag = null;      // {joint, moved} while a keypoint is dragged

async function api(path, body) {
  const opt = body === undefined ? {} : {
    method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body),
  };
  const r = await fetch(path, opt);
  const doc = await r.json();
  if (!r.ok) throw new Error(doc.error || r.statusText);
  return doc;
}

function status(text, error = false) {
  $("status").textContent = text;
  $("status").className = error ? "error" : "";
}

function clampFrame(i) {
  return Math.max(0, Math.min(info.frames - 1, i));
}

async function show(i) {
  i = clampFrame(i);
  frame = i;
  history.replaceState(null, "", "#" + i);
  $("goto").value = i;
  $("frame").src = `image/${i}.jpg`;
  try {
    const doc = await api("api/show", {frame: i});
    if (doc.frame === frame) { pts = doc; draw(); }  // a later step may have overtaken this one
  } catch (e) { status(e.message, true); }
  for (const k of [i + 1, i - 1]) {
    if (k >= 0 && k < info.frames) new Image().src = `image/${k}.jpg`;  // stepping shows them at once
  }
}

function fit() {
  // The frame as large as the window allows beside the panel, small recordings scaled up too.
  const img = $("frame");
  const room = [window.innerWidth - $("panel").offsetWidth - 36, window.innerHeight - 24];
  const scale = Math.max(0.05, Math.min(room[0] / info.width, room[1] / info.height));
  img.style.width = `${Math.floor(info.width * scale)}px`;
  img.style.height = `${Math.floor(info.height * scale)}px`;
}

function radius() {
  const w = $("frame").clientWidth || info.width;
  return 6 * info.width / w;  // about 6 screen px whatever the zoom
}

function el(name, attrs) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  return e;
}

function draw() {
  if (!pts) return;
  const r = radius();
  const bones = $("bones"), joints = $("joints");
  bones.replaceChildren();
  joints.replaceChildren();
  for (const [a, b] of info.skeleton) {
    const pa = pts.xy[a], pb = pts.xy[b];
    if (pa[0] === null || pb[0] === null) continue;
    const hidden = pts.hidden[a] || pts.hidden[b];
    bones.append(el("line", {x1: pa[0], y1: pa[1], x2: pb[0], y2: pb[1], class: "bone" + (hidden ? " hidden" : "")}));
  }
  pts.xy.forEach(([x, y], j) => {
    if (x === null) return;
    const c = pts.confidence[j];
    const alpha = 0.3 + 0.7 * c;
    const colour = `var(--${pts.source[j]})`;
    if (c < info.threshold) joints.append(el("circle", {cx: x, cy: y, r: 1.8 * r, class: "lowring"}));
    if (j === selected) joints.append(el("circle", {cx: x, cy: y, r: 2.4 * r, class: "selring"}));
    const dot = el("circle", {cx: x, cy: y, r: r, class: "joint" + (pts.hidden[j] ? " hidden" : ""), "data-j": j});
    dot.style.fill = colour;
    dot.style.fillOpacity = alpha;
    if (pts.hidden[j]) { dot.style.stroke = colour; dot.style.strokeOpacity = alpha; }
    const title = el("title", {});
    title.textContent = `${info.joints[j]}: ${pts.source[j]}, confidence ${c.toFixed(2)}` +
      (pts.hidden[j] ? ", under the blanket" : "");
    dot.append(title);
    joints.append(dot);
  });
  table();
  const p = pts.progress;
  $("current").textContent = `frame ${frame} of ${info.frames - 1}`;
  $("progress").textContent = `reviewed ${p.reviewed} of ${p.frames} frames · ${p.corrections} correction${p.corrections === 1 ? "" : "s"}`;
}

function table() {
  const body = document.querySelector("#joints-table tbody");
  body.replaceChildren();
  info.joints.forEach((name, j) => {
    const tr = document.createElement("tr");
    const c = pts.confidence[j], placed = pts.xy[j][0] !== null;
    tr.className = (j === selected ? "selected " : "") + (c < info.threshold ? "low" : "");
    tr.dataset.j = j;
    tr.innerHTML = `<td><span class="swatch ${pts.source[j]}"></span>${name}</td>` +
      `<td>${placed ? pts.source[j] : "not placed"}</td><td class="conf">${c.toFixed(2)}</td>` +
      `<td><input type="checkbox" class="hide" ${pts.hidden[j] ? "checked" : ""} ${placed ? "" : "disabled"}` +
      ` aria-label="${name} under the blanket"></td>`;
    tr.addEventListener("click", (e) => {
      if (e.target.classList.contains("hide")) return;
      selected = j; draw();
    });
    tr.querySelector(".hide").addEventListener("change", (e) => setHidden(j, e.target.checked));
    body.append(tr);
  });
}

function imagePoint(e) {
  const svg = $("overlay");
  const p = new DOMPoint(e.clientX, e.clientY).matrixTransform(svg.getScreenCTM().inverse());
  return [Math.max(0, Math.min(info.width, p.x)), Math.max(0, Math.min(info.height, p.y))];
}

async function move(j, x, y) {
  status("saving…");
  try {
    const at = frame;
    const doc = await api("api/move", {frame: at, joint: j, x, y});
    if (doc.frame === frame) pts = doc;  // the person may have stepped on meanwhile
    status(`saved ${info.joints[j]} at frame ${at}; flow carried it to ${doc.carried} frames`);
  } catch (e) {
    status(e.message, true);
    pts = await api(`api/frame?i=${frame}`).catch(() => pts);  // back to what is stored
  }
  draw();
}

async function setHidden(j, hidden) {
  try {
    const at = frame;
    const doc = await api("api/hidden", {frame: at, joint: j, hidden});
    if (doc.frame === frame) pts = doc;
    status(`${info.joints[j]} ${hidden ? "under the blanket" : "visible"} from frame ${at}`);
  } catch (e) { status(e.message, true); }
  draw();
}

async function undo() {
  try {
    const doc = await api("api/undo", {});
    if (doc.frame === null) {
      status(doc.undone ? "undone" : "nothing to undo");
      if (doc.undone) { pts = await api(`api/frame?i=${frame}`); draw(); }
      return;
    }
    status(`undone (frame ${doc.frame})`);
    if (doc.frame !== frame) { await show(doc.frame); } else { pts = doc.points; draw(); }
  } catch (e) { status(e.message, true); }
}

async function nextLow(step) {
  try {
    const doc = await api(`api/low?from=${frame}&step=${step}`);
    if (doc.frame === null) status(`no frame has a keypoint below ${info.threshold}`);
    else { status(""); await show(doc.frame); }
  } catch (e) { status(e.message, true); }
}

function wire() {
  const svg = $("overlay");
  svg.addEventListener("pointerdown", (e) => {
    const j = e.target.dataset ? e.target.dataset.j : undefined;
    if (j === undefined) {
      // A click beside the keypoints places the selected joint where it has no position yet.
      if (selected !== null && pts && pts.xy[selected][0] === null) move(selected, ...imagePoint(e));
      return;
    }
    selected = Number(j);
    drag = {joint: selected, moved: false};
    svg.setPointerCapture(e.pointerId);
    draw();
    e.preventDefault();
  });
  svg.addEventListener("pointermove", (e) => {
    if (!drag) return;
    drag.moved = true;
    pts.xy[drag.joint] = imagePoint(e);
    draw();
  });
  svg.addEventListener("pointerup", (e) => {
    if (!drag) return;
    const d = drag;
    drag = null;
    if (d.moved) move(d.joint, ...imagePoint(e));
  });
  $("frame").addEventListener("load", draw);
  window.addEventListener("resize", () => { fit(); draw(); });
  $("prev").onclick = () => show(frame - 1);
  $("next").onclick = () => show(frame + 1);
  $("low").onclick = () => nextLow(1);
  $("undo").onclick = undo;
  $("goto").addEventListener("change", (e) => show(Number(e.target.value)));
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" && e.target.type === "number") return;
    if ((e.ctrlKey || e.metaKey) && e.key === "z") { e.preventDefault(); undo(); return; }
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    const step = e.shiftKey ? 10 : 1;
    if (e.key === "ArrowRight") show(frame + step);
    else if (e.key === "ArrowLeft") show(frame - step);
    else if (e.key === "Home") show(0);
    else if (e.key === "End") show(info.frames - 1);
    else if (e.key === "n") nextLow(1);
    else if (e.key === "N") nextLow(-1);
    else if (e.key === "h" && selected !== null && pts) setHidden(selected, !pts.hidden[selected]);
    else return;
    e.preventDefault();
  });
}

async function start() {
  info = await api("api/info");
  document.title = `${info.recording} · BlanketGen correction`;
  $("title").textContent = info.recording;
  $("file").textContent = `annotation ${info.annotation} · ${info.width}x${info.height} px, ${info.fps} fps`;
  $("threshold").textContent = `confidence < ${info.threshold}`;
  $("goto").max = info.frames - 1;
  const svg = $("overlay");
  svg.setAttribute("viewBox", `0 0 ${info.width} ${info.height}`);
  svg.setAttribute("preserveAspectRatio", "none");
  fit();
  wire();
  const fromHash = parseInt(location.hash.slice(1), 10);
  await show(Number.isFinite(fromHash) ? fromHash : 0);
}

start().catch((e) => status(e.message, true));
