// aam annotate: the page. Plain JavaScript, no build step.
// Points are 0-based image pixels (x, y) with pixel centres on integers, as in aam;
// the server writes them 1-based into NAME.pts.
"use strict";
(function () {
  const HIT = 10;            // screen pixels within which a click grabs a point
  const DRAG_START = 2;      // screen pixels a point must move before a drag counts
  const MAX_UNDO = 500;

  const $ = (id) => document.getElementById(id);
  const enc = encodeURIComponent;
  const canvas = $("canvas");
  const ctx = canvas.getContext("2d");
  const tview = $("template-view");
  const tctx = tview.getContext("2d");

  const S = {
    template: null, model: null, images: [], counts: { done: 0, total: 0 },
    index: -1, name: null, img: null, width: 0, height: 0,
    points: [], occluded: [], selected: -1, next: -1,
    histories: new Map(),             // image name -> { undo: [], redo: [] }
    view: { scale: 1, ox: 0, oy: 0 },
    mode: "point", box: null, labels: true,
    error: null, replace: false, loading: false, busy: false, openToken: 0,
    drag: null, hover: -1, space: false, mouse: null,
  };

  // ------------------------------------------------------------------ server
  async function api(method, path, body) {
    const opt = { method, cache: "no-store", headers: {} };
    if (body !== undefined) {
      opt.headers["Content-Type"] = "application/json";
      opt.body = JSON.stringify(body);
    }
    const r = await fetch(path, opt);
    let data = null;
    try { data = await r.json(); } catch (e) { data = null; }
    if (!r.ok) {
      const err = new Error((data && data.error) || `${r.status} ${r.statusText}`);
      err.status = r.status;
      throw err;
    }
    return data;
  }

  // Saves: one request at a time, the newest state of each image wins.
  const pending = new Map();
  let pump = null;

  function bodyNow() {
    return { points: S.points.map((p) => p && [p[0], p[1]]), occluded: S.occluded.slice(), replace_malformed: S.replace };
  }

  function save() {
    if (!S.name || S.loading) return;
    pending.set(S.name, bodyNow());
    setSaveStatus("busy", "saving…");
    if (!pump) pump = runPump();
  }

  async function runPump() {
    while (pending.size) {
      const [name, body] = pending.entries().next().value;
      pending.delete(name);
      try {
        onSaved(name, await api("POST", `/api/landmarks/${enc(name)}`, body));
      } catch (e) {
        const retry = e.status === undefined || e.status >= 500;
        if (retry && !pending.has(name)) pending.set(name, body);
        setSaveStatus("bad", `${name} not saved: ${e.message}` + (retry ? " (retrying)" : ""));
        pump = null;
        if (retry) setTimeout(() => { if (!pump && pending.size) pump = runPump(); }, 2000);
        return;
      }
    }
    pump = null;
    setSaveStatus("ok", "all changes saved");
  }

  async function flush() {
    while (pump) await pump;
  }

  function onSaved(name, r) {
    const item = S.images.find((it) => it.name === name);
    if (item) item.status = r.status;
    if (r.counts) S.counts = r.counts;
    if (name === S.name) S.error = r.error;
    renderImageList();
    renderBanner();
  }

  function setSaveStatus(kind, text) {
    const el = $("save-status");
    el.className = kind;
    el.textContent = text;
  }

  // ------------------------------------------------------------------ geometry
  function toScreen(p) {
    return [S.view.ox + (p[0] + 0.5) * S.view.scale, S.view.oy + (p[1] + 0.5) * S.view.scale];
  }
  function toImage(sx, sy) {
    return [(sx - S.view.ox) / S.view.scale - 0.5, (sy - S.view.oy) / S.view.scale - 0.5];
  }
  function eventPos(e) {
    const r = canvas.getBoundingClientRect();
    return [e.clientX - r.left, e.clientY - r.top];
  }
  function nearest(pos, radius) {
    let best = -1, bestD = radius * radius;
    S.points.forEach((p, i) => {
      if (!p) return;
      const q = toScreen(p), d = (q[0] - pos[0]) ** 2 + (q[1] - pos[1]) ** 2;
      if (d <= bestD) { best = i; bestD = d; }
    });
    return best;
  }
  function firstUnplaced(from) {
    const n = S.points.length;
    for (let k = 0; k < n; k++) {
      const j = (((from + k) % n) + n) % n;
      if (!S.points[j]) return j;
    }
    return -1;
  }
  function placedCount() { return S.points.filter((p) => p).length; }

  // Where the next point probably goes: the template mapped by the least-squares
  // similarity that takes its placed points onto theirs.
  function ghost() {
    const n = S.next;
    if (n < 0 || !S.template) return null;
    const T = S.template.points, src = [], dst = [];
    S.points.forEach((p, i) => { if (p && i !== n) { src.push(T[i]); dst.push(p); } });
    if (src.length < 2) return null;
    const mean = (a) => [a.reduce((s, p) => s + p[0], 0) / a.length, a.reduce((s, p) => s + p[1], 0) / a.length];
    const ms = mean(src), md = mean(dst);
    let ss = 0, sa = 0, sb = 0;
    for (let k = 0; k < src.length; k++) {
      const sx = src[k][0] - ms[0], sy = src[k][1] - ms[1], dx = dst[k][0] - md[0], dy = dst[k][1] - md[1];
      ss += sx * sx + sy * sy; sa += sx * dx + sy * dy; sb += sx * dy - sy * dx;
    }
    if (ss <= 1e-12) return null;
    const a = sa / ss, b = sb / ss, qx = T[n][0] - ms[0], qy = T[n][1] - ms[1];
    return [a * qx - b * qy + md[0], b * qx + a * qy + md[1]];
  }

  function fitView() {
    if (!S.img) return;
    const r = canvas.getBoundingClientRect();
    const s = Math.min(r.width / S.width, r.height / S.height) * 0.94;
    S.view = { scale: s, ox: (r.width - S.width * s) / 2, oy: (r.height - S.height * s) / 2 };
    redraw();
  }
  function zoomAt(pos, factor) {
    const v = S.view, ns = Math.min(64, Math.max(0.05, v.scale * factor)), k = ns / v.scale;
    v.ox = pos[0] - (pos[0] - v.ox) * k;
    v.oy = pos[1] - (pos[1] - v.oy) * k;
    v.scale = ns;
    redraw();
  }
  function canvasCentre() {
    const r = canvas.getBoundingClientRect();
    return [r.width / 2, r.height / 2];
  }

  // ------------------------------------------------------------------ drawing
  let raf = 0;
  function redraw() {
    if (!raf) raf = requestAnimationFrame(() => { raf = 0; render(); });
  }

  function label(c, text, x, y, color) {
    c.lineWidth = 3;
    c.strokeStyle = "rgba(0,0,0,.85)";
    c.strokeText(text, x, y);
    c.fillStyle = color;
    c.fillText(text, x, y);
  }

  function render() {
    const dpr = window.devicePixelRatio || 1, r = canvas.getBoundingClientRect();
    const w = Math.max(1, Math.round(r.width * dpr)), h = Math.max(1, Math.round(r.height * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, r.width, r.height);
    renderTemplate();
    if (!S.img) return;
    const v = S.view;
    ctx.imageSmoothingEnabled = v.scale < 4;
    ctx.drawImage(S.img, v.ox, v.oy, S.width * v.scale, S.height * v.scale);

    ctx.lineWidth = 1.5;
    ctx.strokeStyle = "rgba(57,214,195,.8)";
    for (const [idx, closed] of S.template.contours) {
      const seq = closed && idx.length > 2 ? idx.concat([idx[0]]) : idx;
      ctx.beginPath();
      for (let k = 1; k < seq.length; k++) {
        const a = S.points[seq[k - 1]], b = S.points[seq[k]];
        if (!a || !b) continue;
        const A = toScreen(a), B = toScreen(b);
        ctx.moveTo(A[0], A[1]);
        ctx.lineTo(B[0], B[1]);
      }
      ctx.stroke();
    }

    ctx.font = "600 11px system-ui, sans-serif";
    ctx.textBaseline = "bottom";
    const g = ghost();
    if (g) {
      const [x, y] = toScreen(g);
      ctx.setLineDash([3, 3]);
      ctx.lineWidth = 1.5;
      ctx.strokeStyle = "#ff9d2e";
      ctx.beginPath(); ctx.arc(x, y, 7, 0, 2 * Math.PI); ctx.stroke();
      ctx.setLineDash([]);
      label(ctx, String(S.next), x + 8, y - 5, "#ff9d2e");
    }

    S.points.forEach((p, i) => {
      if (!p) return;
      const [x, y] = toScreen(p), sel = i === S.selected, occ = S.occluded[i];
      ctx.beginPath();
      ctx.arc(x, y, sel ? 5.5 : i === S.hover ? 4.5 : 3.5, 0, 2 * Math.PI);
      if (occ) {
        ctx.fillStyle = "rgba(0,0,0,.45)"; ctx.fill();
        ctx.lineWidth = 2; ctx.strokeStyle = "#ff5d5d"; ctx.stroke();
      } else {
        ctx.fillStyle = sel ? "#ffcc4d" : "#39d6c3"; ctx.fill();
        ctx.lineWidth = 1.2; ctx.strokeStyle = i === S.hover ? "#fff" : "rgba(0,0,0,.8)"; ctx.stroke();
      }
      if (sel) { ctx.lineWidth = 1.5; ctx.strokeStyle = "#ffcc4d"; ctx.beginPath(); ctx.arc(x, y, 9, 0, 2 * Math.PI); ctx.stroke(); }
      if (S.labels) label(ctx, String(i), x + 5, y - 3, occ ? "#ffb3b3" : sel ? "#ffcc4d" : "#e9fffb");
    });

    const box = S.drag && S.drag.kind === "box" ? rectOf(S.drag.a, S.drag.b) : S.box;
    if (box) {
      const a = toScreen([box[0] - 0.5, box[1] - 0.5]);
      ctx.setLineDash([6, 4]); ctx.lineWidth = 1.5; ctx.strokeStyle = "#ff9d2e";
      ctx.strokeRect(a[0], a[1], box[2] * v.scale, box[3] * v.scale);
      ctx.setLineDash([]);
    }
    $("hud-zoom").textContent = `zoom ${Math.round(v.scale * 100)}%`;
    if (S.mouse) {
      const q = toImage(S.mouse[0], S.mouse[1]);
      $("hud-pos").textContent = `x ${q[0].toFixed(1)}  y ${q[1].toFixed(1)}`;
    }
  }

  // The template as a small diagram: the next point orange, placed ones teal.
  function renderTemplate() {
    const dpr = window.devicePixelRatio || 1, W = 240, H = 190;
    if (tview.width !== W * dpr) { tview.width = W * dpr; tview.height = H * dpr; }
    tctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    tctx.clearRect(0, 0, W, H);
    if (!S.template) return;
    const T = S.template.points;
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (const [x, y] of T) { x0 = Math.min(x0, x); y0 = Math.min(y0, y); x1 = Math.max(x1, x); y1 = Math.max(y1, y); }
    const s = Math.min((W - 28) / Math.max(x1 - x0, 1e-9), (H - 28) / Math.max(y1 - y0, 1e-9));
    const ox = (W - (x1 - x0) * s) / 2, oy = (H - (y1 - y0) * s) / 2;
    const at = (p) => [ox + (p[0] - x0) * s, oy + (p[1] - y0) * s];
    tctx.lineWidth = 1;
    tctx.strokeStyle = "#3c4552";
    for (const [idx, closed] of S.template.contours) {
      tctx.beginPath();
      idx.forEach((i, k) => { const q = at(T[i]); if (k) tctx.lineTo(q[0], q[1]); else tctx.moveTo(q[0], q[1]); });
      if (closed) tctx.closePath();
      tctx.stroke();
    }
    T.forEach((p, i) => {
      const q = at(p), placed = !!S.points[i];
      tctx.beginPath();
      tctx.arc(q[0], q[1], i === S.next ? 4.5 : 2.2, 0, 2 * Math.PI);
      tctx.fillStyle = i === S.next ? "#ff9d2e" : S.occluded[i] && placed ? "#ff5d5d" : placed ? "#39d6c3" : "#6b7482";
      tctx.fill();
      if (i === S.selected) { tctx.strokeStyle = "#ffcc4d"; tctx.lineWidth = 1.5; tctx.beginPath(); tctx.arc(q[0], q[1], 6, 0, 2 * Math.PI); tctx.stroke(); }
    });
    if (S.next >= 0) {
      const q = at(T[S.next]);
      tctx.font = "600 12px system-ui, sans-serif";
      tctx.textBaseline = "bottom";
      label(tctx, String(S.next), q[0] + 6, q[1] - 4, "#ff9d2e");
    }
  }

  // ------------------------------------------------------------------ panels
  function renderImageList() {
    const list = $("image-list");
    if (list.children.length !== S.images.length) {
      list.textContent = "";
      S.images.forEach((it, i) => {
        const li = document.createElement("li");
        li.textContent = it.name;
        li.dataset.name = it.name;
        li.addEventListener("click", () => openImage(i));
        list.appendChild(li);
      });
    }
    S.images.forEach((it, i) => {
      const li = list.children[i];
      li.className = `${it.status}${i === S.index ? " current" : ""}`;
      li.title = `${it.name}: ${{ done: "annotated", partial: "unfinished", todo: "not started", malformed: "malformed landmark file" }[it.status] || it.status}`;
    });
    const { done, total } = S.counts;
    $("progress-text").textContent = `${done} / ${total} annotated`;
    $("progress-fill").style.width = total ? `${(100 * done) / total}%` : "0";
  }

  function buildPointList() {
    const list = $("point-list");
    list.textContent = "";
    S.template.names.forEach((name, i) => {
      const li = document.createElement("li");
      const a = document.createElement("span"), b = document.createElement("span"), c = document.createElement("span");
      a.className = "i"; a.textContent = String(i);
      b.className = "name"; b.textContent = name;
      c.className = "xy";
      li.append(a, b, c);
      li.addEventListener("click", () => {
        if (S.points[i]) S.selected = i; else S.next = i;
        updatePanels(); redraw();
      });
      list.appendChild(li);
    });
  }

  function updatePanels() {
    const n = S.template ? S.template.n_points : 0;
    const rows = $("point-list").children;
    for (let i = 0; i < rows.length; i++) {
      const p = S.points[i], li = rows[i];
      li.className = [p ? "placed" : "", p && S.occluded[i] ? "occluded" : "", i === S.next ? "next" : "",
        i === S.selected ? "selected" : ""].join(" ").trim();
      li.lastChild.textContent = p ? `${p[0].toFixed(1)}, ${p[1].toFixed(1)}` : "";
    }
    if (S.next >= 0) {
      $("next-index").textContent = String(S.next);
      $("next-name").textContent = S.template.names[S.next];
    } else {
      $("next-index").textContent = "✓";
      $("next-name").textContent = `all ${n} placed`;
    }
    const sel = S.selected >= 0 && S.points[S.selected] ? S.selected : -1;
    const box = $("sel-occluded");
    box.disabled = sel < 0;
    box.checked = sel >= 0 && S.occluded[sel];
    $("sel-text").textContent = sel >= 0
      ? `${sel} · ${S.template.names[sel]} (${S.points[sel][0].toFixed(1)}, ${S.points[sel][1].toFixed(1)})`
      : "none: click a point";
    $("hud-name").textContent = S.name ? `${S.name}  ${placedCount()}/${n}` : "";
    const h = S.name ? hist() : { undo: [], redo: [] };
    $("btn-undo").disabled = !h.undo.length;
    $("btn-redo").disabled = !h.redo.length;
    $("btn-prev").disabled = S.index <= 0;
    $("btn-next").disabled = S.index >= S.images.length - 1;
    $("btn-copy").disabled = S.index <= 0;
    $("btn-box").classList.toggle("active", S.mode === "box");
    $("btn-propose").title = S.model
      ? `fit the ${S.model.kind} in the drawn box, else in a detected face, and place every point (R)`
      : "place the template in the drawn box (R); start with --template MODEL.npz to fit a model";
    canvas.dataset.placed = String(placedCount());
  }

  function renderBanner() {
    const banner = $("banner");
    if (!S.error) { banner.hidden = true; return; }
    banner.hidden = false;
    $("banner-text").textContent = S.replace
      ? `⚠ ${S.error} — it will be replaced by your annotation once all ${S.template.n_points} points are placed.`
      : `⚠ ${S.error} — the file is kept as it is; your points are saved in the sidecar.`;
    $("btn-replace").hidden = S.replace;
  }

  let toastTimer = 0;
  function toast(text, ms) {
    const el = $("toast");
    el.textContent = text;
    el.hidden = false;
    clearTimeout(toastTimer);
    toastTimer = setTimeout(() => { el.hidden = true; }, ms || 3500);
  }

  function updateAll() { updatePanels(); renderImageList(); renderBanner(); redraw(); }

  // ------------------------------------------------------------------ editing
  function hist() {
    let h = S.histories.get(S.name);
    if (!h) { h = { undo: [], redo: [] }; S.histories.set(S.name, h); }
    return h;
  }
  function snapshot() { return { points: S.points.map((p) => p && p.slice()), occluded: S.occluded.slice() }; }
  function restore(s) {
    S.points = s.points.map((p) => p && p.slice());
    S.occluded = s.occluded.slice();
    S.next = firstUnplaced(0);
    if (S.selected >= 0 && !S.points[S.selected]) S.selected = -1;
  }
  function commit(before) {
    const h = hist();
    h.undo.push(before);
    if (h.undo.length > MAX_UNDO) h.undo.shift();
    h.redo = [];
    save();
    updatePanels();
    redraw();
  }
  function undo() {
    const h = hist();
    if (!S.name || S.loading || !h.undo.length) return;
    h.redo.push(snapshot());
    restore(h.undo.pop());
    save(); updatePanels(); redraw();
  }
  function redo() {
    const h = hist();
    if (!S.name || S.loading || !h.redo.length) return;
    h.undo.push(snapshot());
    restore(h.redo.pop());
    save(); updatePanels(); redraw();
  }
  function place(i, p, occluded) {
    const before = snapshot();
    S.points[i] = [p[0], p[1]];
    S.occluded[i] = !!occluded;
    S.selected = i;
    S.next = firstUnplaced(i + 1);
    commit(before);
  }
  function toggleOccluded() {
    const i = S.selected;
    if (i < 0 || !S.points[i]) { toast("select a point first (click it)"); return; }
    const before = snapshot();
    S.occluded[i] = !S.occluded[i];
    commit(before);
  }
  function removeSelected() {
    const i = S.selected;
    if (i < 0 || !S.points[i]) return;
    const before = snapshot();
    S.points[i] = null;
    S.occluded[i] = false;
    S.selected = -1;
    S.next = i;
    commit(before);
  }
  function selectStep(d) {
    const n = S.points.length;
    if (!placedCount()) return;
    let i = S.selected < 0 ? (d > 0 ? -1 : 0) : S.selected;
    for (let k = 0; k < n; k++) { i = (((i + d) % n) + n) % n; if (S.points[i]) break; }
    S.selected = i;
    updatePanels(); redraw();
  }
  function setPoints(points, occluded) {
    const before = snapshot();
    S.points = points.map((p) => p && [p[0], p[1]]);
    if (occluded) S.occluded = occluded.slice();
    S.next = firstUnplaced(0);
    S.selected = -1;
    commit(before);
  }

  async function copyPrevious() {
    if (S.index <= 0 || S.loading) { toast("no previous image"); return; }
    const prev = S.images[S.index - 1].name, name = S.name;
    await flush();
    let rec;
    try { rec = await api("GET", `/api/landmarks/${enc(prev)}`); } catch (e) { toast(e.message); return; }
    if (name !== S.name) return;
    const n = rec.points.filter((p) => p).length;
    if (!n) { toast(`${prev} has no landmarks to copy`); return; }
    setPoints(rec.points, rec.occluded);
    toast(`copied ${n} points from ${prev}`);
  }

  function placeTemplateInBox(box) {
    const T = S.template.points;
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (const [x, y] of T) { x0 = Math.min(x0, x); y0 = Math.min(y0, y); x1 = Math.max(x1, x); y1 = Math.max(y1, y); }
    const sx = x1 > x0 ? box[2] / (x1 - x0) : 0, sy = y1 > y0 ? box[3] / (y1 - y0) : 0;
    setPoints(T.map(([x, y]) => [box[0] + (x - x0) * (sx || sy), box[1] + (y - y0) * (sy || sx)]));
    S.box = null;
    toast("template placed in the box: drag the points onto the face");
  }

  async function propose() {
    if (!S.img || S.busy || S.loading) return;
    if (!S.model) {
      if (!S.box) { toast("no model (start with --template MODEL.npz): draw a box (B) to place the template in it", 5000); return; }
      placeTemplateInBox(S.box);
      return;
    }
    const name = S.name;
    S.busy = true;
    $("btn-propose").disabled = true;
    toast(S.box ? "fitting the model in the box…" : "finding the face and fitting the model…", 60000);
    try {
      const r = await api("POST", `/api/propose/${enc(name)}`, { box: S.box });
      if (name !== S.name) return;
      S.box = null;
      setPoints(r.points);
      toast(`proposed from the ${r.how}: drag points to correct them`);
    } catch (e) {
      toast(`propose: ${e.message}`, 6000);
    } finally {
      S.busy = false;
      $("btn-propose").disabled = false;
    }
  }

  function setMode(mode) {
    S.mode = mode;
    if (mode === "box") toast("drag a box around the face, then Propose (R)");
    updatePanels(); redraw();
  }

  function rectOf(a, b) {
    const x = Math.min(a[0], b[0]), y = Math.min(a[1], b[1]);
    return [x, y, Math.abs(a[0] - b[0]), Math.abs(a[1] - b[1])];
  }

  // ------------------------------------------------------------------ images
  function loadImage(src) {
    return new Promise((resolve, reject) => {
      const img = new Image();
      img.onload = () => resolve(img);
      img.onerror = () => reject(new Error(`cannot load ${src}`));
      img.src = src;
    });
  }

  async function openImage(i) {
    if (i < 0 || i >= S.images.length) return;
    const token = ++S.openToken;
    await flush();
    if (token !== S.openToken) return;
    const name = S.images[i].name;
    S.loading = true;
    canvas.dataset.loading = "1";
    try {
      const [rec, img] = await Promise.all([api("GET", `/api/landmarks/${enc(name)}`),
        loadImage(`/api/image/${enc(name)}`)]);
      if (token !== S.openToken) return;
      Object.assign(S, {
        index: i, name, img, width: img.naturalWidth, height: img.naturalHeight,
        points: rec.points.map((p) => p && [p[0], p[1]]), occluded: rec.occluded.slice(),
        error: rec.error, replace: false, selected: -1, box: null, mode: "point", drag: null,
      });
      S.images[i].status = rec.status;
      S.next = firstUnplaced(0);
      if (rec.warning) toast(rec.warning, 6000);
      history.replaceState(null, "", `#${enc(name)}`);
      fitView();
      updateAll();
      const li = $("image-list").children[i];
      if (li) li.scrollIntoView({ block: "nearest" });
    } catch (e) {
      toast(`${name}: ${e.message}`, 6000);
    } finally {
      if (token === S.openToken) {
        S.loading = false;
        canvas.dataset.loading = "";
        canvas.dataset.image = S.name || "";
      }
    }
  }

  function go(d) {
    const i = S.index + d;
    if (i >= 0 && i < S.images.length) openImage(i);
  }
  function nextTodo() {
    const n = S.images.length;
    for (let k = 1; k <= n; k++) {
      const j = (S.index + k) % n;
      if (S.images[j].status !== "done") { openImage(j); return; }
    }
    toast("every image is annotated");
  }

  // ------------------------------------------------------------------ input
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());

  canvas.addEventListener("pointerdown", (e) => {
    if (!S.img || S.loading) return;
    canvas.focus();
    const pos = eventPos(e);
    if (e.button === 1 || e.button === 2 || (e.button === 0 && S.space)) {
      S.drag = { kind: "pan", start: pos, ox: S.view.ox, oy: S.view.oy };
      canvas.classList.add("panning");
      canvas.setPointerCapture(e.pointerId);
      e.preventDefault();
      return;
    }
    if (e.button !== 0) return;
    canvas.setPointerCapture(e.pointerId);
    const ip = toImage(pos[0], pos[1]);
    if (S.mode === "box") { S.drag = { kind: "box", a: ip, b: ip }; return; }
    const hit = nearest(pos, HIT);
    if (hit >= 0) {
      // a drag moves the point; a click without motion still places the next one
      // (points may coincide, as closed lips do), or selects when all are placed
      const p = S.points[hit];
      S.drag = { kind: "point", index: hit, before: snapshot(), start: pos, moved: false,
        offset: [p[0] - ip[0], p[1] - ip[1]], place: S.next >= 0 && !e.ctrlKey, shift: e.shiftKey };
      if (!S.drag.place) { S.selected = hit; updatePanels(); redraw(); }
      return;
    }
    if (S.next >= 0) { place(S.next, ip, e.shiftKey); return; }
    const n = nearest(pos, Infinity);          // every point placed: select the nearest
    if (n >= 0) { S.selected = n; updatePanels(); redraw(); }
  });

  canvas.addEventListener("pointermove", (e) => {
    const pos = eventPos(e);
    S.mouse = pos;
    const d = S.drag;
    if (!d) {
      const h = S.img ? nearest(pos, HIT) : -1;
      if (h !== S.hover) { S.hover = h; canvas.classList.toggle("over-point", h >= 0 && S.mode === "point"); }
      redraw();
      return;
    }
    if (d.kind === "pan") {
      S.view.ox = d.ox + pos[0] - d.start[0];
      S.view.oy = d.oy + pos[1] - d.start[1];
    } else if (d.kind === "box") {
      d.b = toImage(pos[0], pos[1]);
    } else if (d.kind === "point") {
      if (!d.moved && Math.hypot(pos[0] - d.start[0], pos[1] - d.start[1]) < DRAG_START) return;
      if (!d.moved) { d.moved = true; S.selected = d.index; updatePanels(); }
      const ip = toImage(pos[0], pos[1]);
      S.points[d.index] = [ip[0] + d.offset[0], ip[1] + d.offset[1]];
    }
    redraw();
  });

  function endDrag() {
    const d = S.drag;
    S.drag = null;
    canvas.classList.remove("panning");
    if (!d) return;
    if (d.kind === "box") {
      const r = rectOf(d.a, d.b);
      if (r[2] >= 4 && r[3] >= 4) {
        S.box = r;
        S.mode = "point";
        toast(S.model ? "box drawn: Propose (R) fits the model in it" : "box drawn: Propose (R) places the template in it");
      }
      updatePanels();
    } else if (d.kind === "point" && d.moved) {
      commit(d.before);
    } else if (d.kind === "point" && d.place && S.next >= 0) {
      place(S.next, toImage(d.start[0], d.start[1]), d.shift);
    }
    redraw();
  }
  canvas.addEventListener("pointerup", endDrag);
  canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("pointerleave", () => { S.mouse = null; });

  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    if (S.img) zoomAt(eventPos(e), Math.exp(-e.deltaY * 0.0015));
  }, { passive: false });

  function showHelp() { $("help").hidden = false; }
  function hideHelp() { $("help").hidden = true; canvas.focus(); }

  document.addEventListener("keydown", (e) => {
    const k = e.key, ctrl = e.ctrlKey || e.metaKey;
    if (!$("help").hidden) {
      if (k === "Escape" || k === "?" || k === "h" || k === "H") { hideHelp(); e.preventDefault(); }
      return;
    }
    if (ctrl && (k === "z" || k === "Z")) { if (e.shiftKey) redo(); else undo(); e.preventDefault(); return; }
    if (ctrl && (k === "y" || k === "Y")) { redo(); e.preventDefault(); return; }
    if (ctrl || e.altKey) return;
    switch (k) {
      case "ArrowRight": case "n": case "N": case "PageDown": go(1); break;
      case "ArrowLeft": case "p": case "P": case "PageUp": go(-1); break;
      case "u": case "U": nextTodo(); break;
      case "o": case "O": toggleOccluded(); break;
      case "Delete": case "Backspace": removeSelected(); break;
      case "c": case "C": copyPrevious(); break;
      case "b": case "B": setMode(S.mode === "box" ? "point" : "box"); break;
      case "r": case "R": propose(); break;
      case "f": case "F": case "0": fitView(); break;
      case "+": case "=": zoomAt(canvasCentre(), 1.25); break;
      case "-": case "_": zoomAt(canvasCentre(), 0.8); break;
      case "l": case "L": S.labels = !S.labels; redraw(); break;
      case "?": case "h": case "H": showHelp(); break;
      case "Tab": selectStep(e.shiftKey ? -1 : 1); break;
      case " ": S.space = true; break;
      case "Escape":
        if (S.mode === "box") S.mode = "point"; else if (S.box) S.box = null; else S.selected = -1;
        updatePanels(); redraw();
        break;
      default: return;
    }
    e.preventDefault();
  });
  document.addEventListener("keyup", (e) => { if (e.key === " ") S.space = false; });

  $("btn-prev").addEventListener("click", () => go(-1));
  $("btn-next").addEventListener("click", () => go(1));
  $("btn-undo").addEventListener("click", undo);
  $("btn-redo").addEventListener("click", redo);
  $("btn-copy").addEventListener("click", copyPrevious);
  $("btn-box").addEventListener("click", () => setMode(S.mode === "box" ? "point" : "box"));
  $("btn-propose").addEventListener("click", propose);
  $("btn-fit").addEventListener("click", fitView);
  $("btn-help").addEventListener("click", showHelp);
  $("btn-help-close").addEventListener("click", hideHelp);
  $("help").addEventListener("click", (e) => { if (e.target === $("help")) hideHelp(); });
  $("btn-replace").addEventListener("click", () => { S.replace = true; renderBanner(); save(); });
  $("sel-occluded").addEventListener("change", () => { toggleOccluded(); canvas.focus(); });
  for (const b of document.querySelectorAll("header button")) b.addEventListener("mouseup", () => canvas.focus());

  window.addEventListener("resize", () => { if (S.img) fitView(); });
  window.addEventListener("beforeunload", (e) => {
    if (!pending.size && !pump) return;
    for (const [name, body] of pending) {
      fetch(`/api/landmarks/${enc(name)}`, { method: "POST", keepalive: true, headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
    }
    e.preventDefault();
    e.returnValue = "";
  });

  // ------------------------------------------------------------------ start
  async function start() {
    let st;
    try { st = await api("GET", "/api/state"); } catch (e) { toast(`cannot reach the server: ${e.message}`, 60000); return; }
    S.template = st.template;
    S.model = st.model;
    S.images = st.images;
    S.counts = st.counts;
    $("folder").textContent = st.folder.split(/[\\/]/).pop();
    $("folder").title = st.folder;
    $("template-source").textContent = `${st.template.n_points} · ${st.template.source}`;
    buildPointList();
    renderImageList();
    if (!S.images.length) {
      toast("no images in this folder (.jpg .jpeg .png .bmp .tif .tiff)", 60000);
      updatePanels();
      canvas.dataset.loading = "";
      document.body.dataset.ready = "1";
      return;
    }
    const wanted = decodeURIComponent(location.hash.slice(1));
    const i = Math.max(0, S.images.findIndex((it) => it.name === wanted));
    await openImage(i);
    document.body.dataset.ready = "1";
  }

  // For the browser tests and the curious: the state and the view transform.
  window.annotate = {
    state: S, toScreen, toImage, flush, openImage,
    clientOf(p) { const r = canvas.getBoundingClientRect(), q = toScreen(p); return [r.left + q[0], r.top + q[1]]; },
  };
  start();
})();
