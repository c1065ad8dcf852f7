(function () {
"use strict";
var DATA = JSON.parse(document.getElementById("explorer-data").textContent);
var NS = document.getElementById("front").namespaceURI;  // the SVG namespace, no URL literal
var SERIES = DATA.series;
// The curves and frame origins come as integers (explorer.py's page_data): each curve's values
// times its scale, the frame origins over 10^frame_decimals m (decode_page_data in Python).
SERIES.forEach(function (series) {
  var scales = series.scales || {};
  Object.keys(scales).forEach(function (name) {
    series[name] = series[name].map(function (curves, i) {
      return curves.map(function (curve, j) {
        var scale = scales[name][i][j];
        return curve.map(function (v) { return v * scale; });
      });
    });
  });
  if (series.frames && series.frame_decimals !== undefined) {
    var unit = Math.pow(10, series.frame_decimals);
    series.frames = series.frames.map(function (motion) {
      return motion.map(function (frame) {
        return frame.map(function (point) { return point.map(function (v) { return v / unit; }); });
      });
    });
  }
});
var J = DATA.joints;
var JOINT_COLORS = ["#1b4f72", "#b9770e", "#7b241c", "#2e7d32", "#6a1b9a", "#5d6d7e", "#148f77"];
var PLAY_SECONDS = 8;  // wall-clock duration of one pass of the animation
var state = {s: -1, i: -1, frame: 0, pos: 0, playing: false, last: null, zoom: false};

function el(tag, attrs, parent) {
  var e = document.createElementNS(NS, tag);
  for (var k in attrs) { if (Object.prototype.hasOwnProperty.call(attrs, k)) e.setAttribute(k, attrs[k]); }
  if (parent) parent.appendChild(e);
  return e;
}
function text(parent, x, y, content, attrs) {
  var t = el("text", Object.assign({x: x, y: y}, attrs || {}), parent);
  t.textContent = content;
  return t;
}
function clear(node) { while (node.firstChild) node.removeChild(node.firstChild); }
function fmt(x) {
  if (x === null || x === undefined || !isFinite(x)) return "-";
  var a = Math.abs(x);
  if (a === 0 || (a >= 1e-2 && a < 1e4)) return x.toPrecision(4);
  return x.toExponential(3).replace("e+", "e");
}
// The labels of an axis's ticks, all in one format: plain decimals, all with the same number
// of decimals; or, when a tick is below 1e-2 or from 1e4 up (or a log axis spans more than a
// factor 100), exponent notation, all with the same mantissa digits (8.0e3, 1.0e4, 1.2e4).
// The fewest digits that show every tick exactly; zero is "0" in exponent notation.
function tickLabels(values, log) {
  var sizes = values.filter(function (v) { return v !== 0; }).map(Math.abs);
  var big = sizes.length && (Math.min.apply(null, sizes) < 1e-2 || Math.max.apply(null, sizes) >= 1e4
    || (log && Math.max.apply(null, sizes) / Math.min.apply(null, sizes) > 100));
  var format = big ? function (v, d) { return v === 0 ? "0" : v.toExponential(d).replace("e+", "e"); }
                   : function (v, d) { return v.toFixed(d); };
  var most = big ? 3 : 8, labels = [];
  for (var d = 0; d <= most; d++) {
    labels = values.map(function (v) { return format(v, d); });
    if (values.every(function (v, i) { return Math.abs(Number(labels[i]) - v) <= 1e-9 * Math.abs(v); })) break;
  }
  return labels;
}
function scale(d0, d1, r0, r1, log) {
  var f = log ? Math.log10 : function (v) { return v; };
  var a = f(d0), b = f(d1);
  if (b === a) { b = a + 1; }
  var s = function (v) { return r0 + (f(v) - a) / (b - a) * (r1 - r0); };
  s.log = log; s.d0 = d0; s.d1 = d1; s.r0 = r0; s.r1 = r1;
  return s;
}
function logTicks(lo, hi) {
  var all = [];
  for (var e = Math.floor(Math.log10(lo)) - 1; e <= Math.ceil(Math.log10(hi)); e++) {
    for (var m = 1; m < 10; m++) {
      var v = m * Math.pow(10, e);
      if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) all.push({v: v, m: m});
    }
  }
  var major = all.filter(function (t) { return t.m === 1; });
  if (major.length < 2) major = all.filter(function (t) { return t.m === 1 || t.m === 2 || t.m === 5; });
  if (major.length < 3) major = all;
  if (major.length < 3) return linearTicks(lo, hi, 4);  // less than a factor of ~3: plain steps
  return {minor: all.map(function (t) { return t.v; }), major: major.map(function (t) { return t.v; })};
}
function linearTicks(lo, hi, count) {
  var span = hi - lo;
  if (!(span > 0)) return {minor: [lo], major: [lo]};
  var step = Math.pow(10, Math.floor(Math.log10(span / count)));
  var err = span / count / step;
  if (err >= 7.07) step *= 10; else if (err >= 3.16) step *= 5; else if (err >= 1.41) step *= 2;
  var out = [];
  for (var v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return {minor: out, major: out};
}
function ticksOf(s, count) { return s.log ? logTicks(s.d0, s.d1) : linearTicks(s.d0, s.d1, count || 5); }
function extent(values, log) {
  var v = values.filter(function (x) { return x !== null && isFinite(x) && (!log || x > 0); });
  if (!v.length) return log ? [1e-6, 1e-4] : [0, 1];
  return [Math.min.apply(null, v), Math.max.apply(null, v)];
}
function padded(lo, hi, log, fraction) {
  if (log) { var r = Math.pow(hi / lo, fraction) * 1.05; return [lo / r, hi * r]; }
  var span = hi - lo; if (span === 0) span = Math.abs(hi) || 1;
  return [lo - fraction * span, hi + fraction * span];
}
// Axes, grid and tick labels of a plot box; returns nothing.
function axes(g, box, xs, ys, xlabel, ylabel, opts) {
  opts = opts || {};
  var xt = ticksOf(xs, opts.xcount || 6), yt = ticksOf(ys, opts.ycount || 5);
  xt.minor.forEach(function (v) { var x = xs(v); el("line", {x1: x, x2: x, y1: box.y, y2: box.y + box.h, "class": "grid"}, g); });
  yt.minor.forEach(function (v) { var y = ys(v); el("line", {x1: box.x, x2: box.x + box.w, y1: y, y2: y, "class": "grid"}, g); });
  el("rect", {x: box.x, y: box.y, width: box.w, height: box.h, "class": "frame"}, g);
  var gx = el("g", {"class": "ticks-x"}, g), gy = el("g", {"class": "ticks-y"}, g);
  var xl = tickLabels(xt.major, xs.log), yl = tickLabels(yt.major, ys.log);
  xt.major.forEach(function (v, k) {
    var x = xs(v);
    el("line", {x1: x, x2: x, y1: box.y + box.h, y2: box.y + box.h + 4, stroke: "#888"}, g);
    if (!opts.noXLabels) text(gx, x, box.y + box.h + 15, xl[k], {"text-anchor": "middle"});
  });
  yt.major.forEach(function (v, k) {
    var y = ys(v);
    el("line", {x1: box.x - 4, x2: box.x, y1: y, y2: y, stroke: "#888"}, g);
    text(gy, box.x - 6, y + 4, yl[k], {"text-anchor": "end"});
  });
  if (xlabel) text(g, box.x + box.w / 2, box.y + box.h + 32, xlabel, {"text-anchor": "middle", "class": "axis-label"});
  if (ylabel) {
    var cy = box.y + box.h / 2, cx = box.x - (opts.ylabelOffset || 54);
    text(g, cx, cy, ylabel, {"text-anchor": "middle", "class": "axis-label", transform: "rotate(-90 " + cx + " " + cy + ")"});
  }
  if (ys.d0 < 0 && ys.d1 > 0 && !ys.log) el("line", {x1: box.x, x2: box.x + box.w, y1: ys(0), y2: ys(0), stroke: "#aaa"}, g);
}
function stepsPath(xs, ys, x, y) {  // a steps-post line through (x[i], y[i])
  var d = "", started = false;
  for (var i = 0; i < x.length; i++) {
    if (x[i] === null || y[i] === null) continue;
    var px = xs(x[i]).toFixed(1), py = ys(y[i]).toFixed(1);
    if (!started) { d += "M" + px + " " + py; started = true; }
    else { d += "H" + px + "V" + py; }
  }
  return d;
}
function linePath(xs, ys, x, y) {
  var d = "";
  for (var i = 0; i < x.length; i++) d += (i ? "L" : "M") + xs(x[i]).toFixed(1) + " " + ys(y[i]).toFixed(1);
  return d;
}
function marker(shape, x, y, r, attrs, parent) {
  var pts;
  if (shape === "diamond") pts = [[x, y - r * 1.3], [x + r * 1.3, y], [x, y + r * 1.3], [x - r * 1.3, y]];
  else if (shape === "triangle-up") pts = [[x, y - r * 1.3], [x + r * 1.2, y + r], [x - r * 1.2, y + r]];
  else if (shape === "triangle-down") pts = [[x, y + r * 1.3], [x + r * 1.2, y - r], [x - r * 1.2, y - r]];
  else pts = [[x - r, y - r], [x + r, y - r], [x + r, y + r], [x - r, y + r]];
  attrs.points = pts.map(function (p) { return p[0].toFixed(1) + "," + p[1].toFixed(1); }).join(" ");
  return el("polygon", attrs, parent);
}
function pointLabel(s, i) {
  var series = SERIES[s];
  if (series.kind === "techniques") return "the paper's " + series.labels[i] + " technique";
  var label = series.name + ": front point " + (i + 1) + " of " + series.work.length +
    (series.front_size > series.work.length ? " shown (of " + series.front_size + ")" : "");
  var names = {best_work: "lowest work", knee: "knee", lowest_peak: "lowest peak torque"};
  var tags = [];
  for (var key in series.choices) { if (series.choices[key] === i) tags.push(names[key] || key); }
  return label + (tags.length ? " (" + tags.join(", ") + ")" : "");
}
function ratio(s, i) {
  var b = SERIES[s].bound;
  return (b !== null && b !== undefined && b > 0) ? SERIES[s].work[i] / b : null;
}
function boundsKnown() { return SERIES.some(function (s) { return s.bound !== null && s.bound !== undefined; }); }

// ---------------------------------------------------------------- front
var front = {};
function drawFront() {
  var svg = document.getElementById("front");
  clear(svg);
  var box = {x: 78, y: 14, w: 505, h: 362};
  // The whole picture (fronts, techniques, bound), or, zoomed, the fronts alone.
  var works = [], peaks = [];
  var zoom = state.zoom && SERIES.some(function (s) { return s.kind === "run" && s.work.length; });
  SERIES.forEach(function (s) {
    if (zoom && s.kind !== "run") return;
    works = works.concat(s.work); peaks = peaks.concat(s.peak);
    if (s.bound && !zoom) works.push(s.bound);
  });
  var xe = extent(works, true), ye = extent(peaks, true);
  var xd = padded(xe[0], xe[1], true, 0.04), yd = padded(ye[0], ye[1], true, 0.04);
  var xs = scale(xd[0], xd[1], box.x, box.x + box.w, true);
  var ys = scale(yd[0], yd[1], box.y + box.h, box.y, true);
  front = {xs: xs, ys: ys, box: box};
  function inside(w, p) { return w >= xd[0] && w <= xd[1] && p >= yd[0] && p <= yd[1]; }
  axes(svg, box, xs, ys, DATA.axes.x, DATA.axes.y, {ylabelOffset: 62});
  var drawnBounds = [];
  SERIES.forEach(function (s) {
    if (s.bound && drawnBounds.indexOf(s.bound) < 0 && s.bound >= xd[0] && s.bound <= xd[1]) {
      drawnBounds.push(s.bound);
      var x = xs(s.bound);
      el("line", {x1: x, x2: x, y1: box.y, y2: box.y + box.h, stroke: "#000", "stroke-dasharray": "6 4", "stroke-width": 1.2, "data-testid": "bound-line"}, svg);
      text(svg, x + 4, box.y + 12 + 13 * (drawnBounds.length - 1), "lower bound " + fmt(s.bound) + " J", {"font-size": 11});
    }
  });
  var layer = el("g", {}, svg);
  SERIES.forEach(function (s, si) {
    if (s.kind !== "run" || !s.work.length) return;
    el("path", {d: stepsPath(xs, ys, s.work, s.peak), fill: "none", stroke: s.color, "stroke-width": 1.2, "stroke-opacity": SERIES.length > 2 ? 0.5 : 0.8}, layer);
  });
  SERIES.forEach(function (s, si) {
    s.work.forEach(function (w, i) {
      if (!inside(w, s.peak[i])) return;  // a technique off the zoomed front
      var x = xs(w), y = ys(s.peak[i]), node;
      if (s.kind === "techniques") {
        node = marker(s.shapes[i], x, y, 5.5, {fill: s.colors[i], "class": "technique", "data-testid": "technique-" + s.labels[i]}, layer);
        var below = s.labels[i] === "bilinear";  // it sits just below linear: label it apart
        text(layer, below ? x - 8 : x + 8, below ? y + 15 : y - 6, s.labels[i], {fill: s.colors[i], "font-size": 11, "text-anchor": below ? "end" : "start"});
      } else {
        node = el("circle", {cx: x.toFixed(1), cy: y.toFixed(1), r: 4.2, fill: s.color, "class": "point", "data-testid": "point-" + si + "-" + i, "data-series": si, "data-index": i}, layer);
      }
      node.addEventListener("mouseenter", function () { showTooltip(si, i, x, y); });
      node.addEventListener("mouseleave", hideTooltip);
      // The tooltip goes with the click: it would stay over the panels the click changes.
      node.addEventListener("click", function () { hideTooltip(); select(si, i); });
    });
  });
  front.ring = el("circle", {r: 8, fill: "none", stroke: "#000", "stroke-width": 2, visibility: "hidden", "pointer-events": "none", "data-testid": "selection-ring"}, svg);
  front.inside = inside;
  placeRing();
  drawLegend();
}
function placeRing() {
  if (state.s < 0) return;
  var w = SERIES[state.s].work[state.i], p = SERIES[state.s].peak[state.i];
  front.ring.setAttribute("cx", front.xs(w));
  front.ring.setAttribute("cy", front.ys(p));
  front.ring.setAttribute("visibility", front.inside(w, p) ? "visible" : "hidden");
}
function drawLegend() {
  var legend = document.getElementById("legend");
  clear(legend);
  var seen = {};
  function item(color, label, shape) {
    var span = document.createElement("span"); span.className = "item";
    var swatch = document.createElement("i"); swatch.style.background = color;
    if (shape === "line") { swatch.style.height = "0"; swatch.style.borderTop = "2px dashed #000"; swatch.style.background = "none"; }
    else if (shape !== "circle") swatch.style.borderRadius = "0"; else swatch.style.borderRadius = "50%";
    span.appendChild(swatch); span.appendChild(document.createTextNode(label)); legend.appendChild(span);
  }
  SERIES.forEach(function (s) {
    if (s.kind !== "run" || seen[s.group]) return;
    seen[s.group] = true;
    var runs = SERIES.filter(function (t) { return t.kind === "run" && t.group === s.group; });
    var n = runs.reduce(function (a, t) { return a + t.work.length; }, 0);
    item(s.color, s.group + (DATA.kind === "batch" ? " (" + runs.length + " run" + (runs.length > 1 ? "s" : "") + ", " : " (") + n + " points)", "circle");
  });
  SERIES.forEach(function (s) { if (s.kind === "techniques") s.labels.forEach(function (name, i) { item(s.colors[i], name, "square"); }); });
  if (boundsKnown()) item("#000", "lower bound on W", "line");
  if (DATA.technique_note) { var note = document.createElement("span"); note.className = "item note"; note.textContent = "(" + DATA.technique_note + ")"; legend.appendChild(note); }
}
function showTooltip(s, i, x, y) {
  var tip = document.getElementById("tooltip"), series = SERIES[s];
  clear(tip);
  var lines = [pointLabel(s, i), "W = " + fmt(series.work[i]) + " J"];
  var r = ratio(s, i);
  if (r !== null) lines.push("W / bound = " + r.toFixed(3));
  var peaks = series.peak_joint[i] || [];
  lines.push("peaks: " + peaks.map(function (p, j) { return "\u0393" + (j + 1) + " " + fmt(p); }).join(", ") + " Nm");
  lines.forEach(function (line, k) {
    var div = document.createElement("div"); div.textContent = line;
    if (k === 0) div.style.fontWeight = "600";
    tip.appendChild(div);
  });
  tip.style.left = (x + 12) + "px";
  tip.style.display = "block";
  // Below the point in the upper half of the plot, above it in the lower half.
  tip.style.top = (y < 220 ? y + 12 : y - tip.offsetHeight - 12) + "px";
  if (x > 360) { tip.style.left = ""; tip.style.right = (600 - x + 12) + "px"; } else tip.style.right = "";
}
function hideTooltip() { document.getElementById("tooltip").style.display = "none"; }

// ---------------------------------------------------------------- detail panel
function setValue(id, value, unit) {
  var node = document.getElementById(id);
  node.textContent = value === null ? "-" : fmt(value) + (unit ? " " + unit : "");
  node.setAttribute("data-value", value === null ? "" : String(value));
}
function buildDetail() {
  var table = document.getElementById("detail-joints");
  var head = document.createElement("tr");
  ["joint", "work W\u1d62 (J)", "peak |\u0393\u1d62| (Nm)"].forEach(function (h) { var th = document.createElement("th"); th.textContent = h; head.appendChild(th); });
  table.appendChild(head);
  for (var j = 1; j <= J; j++) {
    var tr = document.createElement("tr");
    var td = document.createElement("td"); td.textContent = String(j); tr.appendChild(td);
    ["detail-work-joint-", "detail-peak-joint-"].forEach(function (prefix) {
      var cell = document.createElement("td"); cell.id = prefix + j; cell.setAttribute("data-testid", prefix + j); cell.textContent = "-";
      tr.appendChild(cell);
    });
    table.appendChild(tr);
  }
  if (!boundsKnown()) document.getElementById("detail-ratio-row").style.display = "none";
}
function fillDetail(s, i) {
  var series = SERIES[s];
  var label = document.getElementById("detail-label");
  label.textContent = pointLabel(s, i);
  label.setAttribute("data-series", String(s)); label.setAttribute("data-index", String(i));
  setValue("detail-work", series.work[i], "J");
  setValue("detail-peak", series.peak[i], "Nm");
  var r = ratio(s, i);
  var cell = document.getElementById("detail-work-ratio");
  cell.textContent = r === null ? "-" : r.toFixed(3); cell.setAttribute("data-value", r === null ? "" : String(r));
  for (var j = 0; j < J; j++) {
    setValue("detail-work-joint-" + (j + 1), series.work_joint[i][j], "");
    setValue("detail-peak-joint-" + (j + 1), series.peak_joint[i][j], "");
  }
  var genes = document.getElementById("detail-genes");
  genes.textContent = series.gene_names.length ? "genes: " + series.gene_names.map(function (n, k) { return n + " = " + fmt(series.genes[i][k]); }).join(", ") : "";
}

// ---------------------------------------------------------------- histories
var hist = {};
var ROWS = [
  {key: "q", label: "angle (deg)", factor: 180 / Math.PI},
  {key: "qd", label: "speed (deg/s)", factor: 180 / Math.PI},
  {key: "torque", label: "torque (Nm)", factor: 1},
  {key: "power", label: "power \u0393\u03c9 (W)", factor: 1}
];
function drawHistories(s, i) {
  var svg = document.getElementById("histories");
  clear(svg);
  var series = SERIES[s], t = series.t;
  // Up to 4 joints in the card's 1020 px; more (a 6- or 7-joint arm) widen it, 130 px a panel.
  var total = J > 4 ? 90 + J * 130 + (J - 1) * 62 : 1020;
  svg.setAttribute("width", String(total));
  var left = 70, top = 22, gapX = J > 4 ? 62 : 78, gapY = 34, width = total - left - 20, height = 660 - top - 48;
  var pw = (width - gapX * (J - 1)) / J, ph = (height - gapY * (ROWS.length - 1)) / ROWS.length;
  var xs0 = t[0], xs1 = series.duration;
  hist = {cursors: [], t: t};
  ROWS.forEach(function (row, r) {
    for (var j = 0; j < J; j++) {
      var box = {x: left + j * (pw + gapX), y: top + r * (ph + gapY), w: pw, h: ph};
      var values = series[row.key][i][j].map(function (v) { return v * row.factor; });
      var e = extent(values.concat(row.key === "q" ? [] : [0]), false);
      var yd = padded(e[0], e[1], false, 0.06);
      var xs = scale(0, xs1, box.x, box.x + box.w, false), ys = scale(yd[0], yd[1], box.y + box.h, box.y, false);
      var g = el("g", {"data-testid": "history-" + row.key + "-" + (j + 1)}, svg);
      axes(g, box, xs, ys, r === ROWS.length - 1 ? "time (s)" : "", j === 0 ? row.label : "", {ycount: 4, xcount: 5, ylabelOffset: 56});
      el("path", {d: linePath(xs, ys, t, values), fill: "none", stroke: JOINT_COLORS[j % JOINT_COLORS.length], "stroke-width": 1.4}, g);
      if (r === 0) text(g, box.x + box.w / 2, box.y - 7, "joint " + (j + 1), {"text-anchor": "middle", "font-weight": 600});
      hist.cursors.push({node: el("line", {y1: box.y, y2: box.y + box.h, stroke: "#c00", "stroke-width": 1, "stroke-opacity": 0.7}, g), xs: xs});
    }
  });
  moveCursors();
}
function moveCursors() {
  if (!hist.cursors) return;
  var t = hist.t[state.frame];
  hist.cursors.forEach(function (c) { var x = c.xs(t); c.node.setAttribute("x1", x); c.node.setAttribute("x2", x); });
}

// ---------------------------------------------------------------- stick figure
var stick = {};
function armPoints(series, i, k) {
  var x = 0, y = 0, angle = 0, out = [[0, 0]];
  for (var j = 0; j < J; j++) {
    angle += series.q[i][j][k];
    x += series.lengths[j] * Math.cos(angle); y += series.lengths[j] * Math.sin(angle);
    out.push([x, y]);
  }
  return out;
}
function drawStick(s, i) {
  if (SERIES[s].frames) { drawStick3d(s, i); return; }
  var svg = document.getElementById("stick");
  clear(svg);
  var series = SERIES[s], n = series.t.length;
  var reach = series.lengths.reduce(function (a, b) { return a + b; }, 0) * 1.1;
  var xs = scale(-reach, reach, 20, 360, false), ys = scale(-reach, reach, 360, 20, false);
  var box = {x: 20, y: 20, w: 340, h: 340};
  el("rect", {x: box.x, y: box.y, width: box.w, height: box.h, "class": "frame"}, svg);
  el("line", {x1: xs(-reach), x2: xs(reach), y1: ys(0), y2: ys(0), "class": "grid"}, svg);
  el("line", {x1: xs(0), x2: xs(0), y1: ys(-reach), y2: ys(reach), "class": "grid"}, svg);
  var tip = [];
  for (var k = 0; k < n; k++) { var p = armPoints(series, i, k); tip.push(p[J]); }
  el("path", {d: linePath(xs, ys, tip.map(function (p) { return p[0]; }), tip.map(function (p) { return p[1]; })), fill: "none", stroke: "#888", "stroke-dasharray": "4 3"}, svg);
  [0, n - 1].forEach(function (k, rank) {
    var p = armPoints(series, i, k);
    el("path", {d: linePath(xs, ys, p.map(function (q) { return q[0]; }), p.map(function (q) { return q[1]; })), fill: "none", stroke: rank ? "#9ecae1" : "#ccc", "stroke-width": 3}, svg);
    text(svg, xs(p[J][0]) + 5, ys(p[J][1]) - 5, rank ? "end" : "start", {fill: "#777"});
  });
  el("rect", {x: xs(0) - 5, y: ys(0) - 5, width: 10, height: 10, fill: "#000"}, svg);
  stick = {series: series, i: i, xs: xs, ys: ys,
           arm: el("path", {fill: "none", stroke: JOINT_COLORS[0], "stroke-width": 4, "stroke-linejoin": "round", "data-testid": "arm"}, svg),
           joints: [], clock: text(svg, 28, 38, "", {})};
  for (var j = 0; j <= J; j++) stick.joints.push(el("circle", {r: 3.5, fill: "#fff", stroke: "#000"}, svg));
  text(svg, 355, 355, (reach / 1.1 * 100).toFixed(1) + " cm reach", {"text-anchor": "end", fill: "#777"});
  var slider = document.getElementById("time-slider");
  slider.max = String(n - 1);
  drawFrame();
}
// ---------------------------------------------------------------- spatial arm (3-D)
// A spatial arm's series carries its frame origins (base, joints, tip; m) at a few instants
// (frames[i][f], at the embedded sample frame_index[f]). They are drawn in an orthographic
// projection: the camera looks at the arm from azimuth az about the world's z axis and
// elevation el above the x-y plane (matplotlib's convention), and a drag turns it.
var VIEWS = {"3d": [-58, 24], top: [-90, 90], front: [-90, 0], side: [0, 0]};
var view = {az: VIEWS["3d"][0] * Math.PI / 180, el: VIEWS["3d"][1] * Math.PI / 180};
function project(p) {  // [right, up] on the screen, m
  var ca = Math.cos(view.az), sa = Math.sin(view.az), ce = Math.cos(view.el), se = Math.sin(view.el);
  return [-sa * p[0] + ca * p[1], -se * (ca * p[0] + sa * p[1]) + ce * p[2]];
}
function nearestFrame(series, k) {
  var best = 0;
  series.frame_index.forEach(function (index, f) { if (Math.abs(index - k) < Math.abs(series.frame_index[best] - k)) best = f; });
  return best;
}
// The centre and radius (m) of a sphere holding the base and every frame of a series, so
// that the scale stays as the view turns or another point of the series is shown.
function boundingSphere(series) {
  if (series.sphere) return series.sphere;
  var low = [0, 0, 0], high = [0, 0, 0], all = [];
  series.frames.forEach(function (motion) { motion.forEach(function (frame) { frame.forEach(function (p) {
    all.push(p);
    for (var a = 0; a < 3; a++) { low[a] = Math.min(low[a], p[a]); high[a] = Math.max(high[a], p[a]); }
  }); }); });
  var centre = [0, 1, 2].map(function (a) { return (low[a] + high[a]) / 2; }), radius = Math.hypot.apply(null, centre);
  all.forEach(function (p) { radius = Math.max(radius, Math.hypot(p[0] - centre[0], p[1] - centre[1], p[2] - centre[2])); });
  series.sphere = [centre, radius || 1];
  return series.sphere;
}
function drawStick3d(s, i) {
  var svg = document.getElementById("stick");
  clear(svg);
  var series = SERIES[s], frames = series.frames[i], n = series.t.length;
  svg.setAttribute("data-az", String(view.az)); svg.setAttribute("data-el", String(view.el));
  var sphere = boundingSphere(series), centre = sphere[0], radius = sphere[1];
  var c = project(centre), half = radius * 1.08;
  var xs = scale(c[0] - half, c[0] + half, 20, 360, false), ys = scale(c[1] - half, c[1] + half, 360, 20, false);
  function path(points) {
    var flat = points.map(project);
    return linePath(xs, ys, flat.map(function (q) { return q[0]; }), flat.map(function (q) { return q[1]; }));
  }
  el("rect", {x: 20, y: 20, width: 340, height: 340, "class": "frame", "data-testid": "view-3d"}, svg);
  // The floor (z = 0) as a faint grid: a square below the motion, inside the sphere of the
  // view's radius about its centre, so that it stays inside the frame in every view.
  var floor = Math.sqrt(Math.max(half * half - centre[2] * centre[2], 0) / 2);
  for (var g = -2; g <= 2; g++) {
    var u = g * floor / 2;
    el("path", {d: path([[centre[0] + u, centre[1] - floor, 0], [centre[0] + u, centre[1] + floor, 0]]), "class": "grid"}, svg);
    el("path", {d: path([[centre[0] - floor, centre[1] + u, 0], [centre[0] + floor, centre[1] + u, 0]]), "class": "grid"}, svg);
  }
  // The world's axes at the base, each a fifth of the view's width long.
  var length = half * 0.4, names = ["x", "y", "z"], colors = ["#c0392b", "#27ae60", "#2e86c1"];
  names.forEach(function (name, a) {
    var end = [0, 0, 0]; end[a] = length;
    el("path", {d: path([[0, 0, 0], end]), stroke: colors[a], "stroke-width": 1.5, fill: "none"}, svg);
    var q = project(end);
    text(svg, xs(q[0]) + 3, ys(q[1]) - 3, name, {fill: colors[a]});
  });
  el("path", {d: path(frames.map(function (f) { return f[f.length - 1]; })), fill: "none", stroke: "#888", "stroke-dasharray": "4 3", "data-testid": "tip-path"}, svg);
  [0, frames.length - 1].forEach(function (f, rank) {
    el("path", {d: path(frames[f]), fill: "none", stroke: rank ? "#9ecae1" : "#ccc", "stroke-width": 3}, svg);
    var q = project(frames[f][frames[f].length - 1]);
    text(svg, xs(q[0]) + 5, ys(q[1]) - 5, rank ? "end" : "start", {fill: "#777"});
  });
  var base = project([0, 0, 0]);
  el("rect", {x: xs(base[0]) - 5, y: ys(base[1]) - 5, width: 10, height: 10, fill: "#000"}, svg);
  stick = {series: series, i: i, xs: xs, ys: ys, path: path, spatial: true,
           arm: el("path", {fill: "none", stroke: JOINT_COLORS[0], "stroke-width": 4, "stroke-linejoin": "round", "data-testid": "arm"}, svg),
           joints: [], clock: text(svg, 28, 38, "", {})};
  for (var j = 0; j < frames[0].length; j++) stick.joints.push(el("circle", {r: 3.5, fill: "#fff", stroke: "#000"}, svg));
  // A scale bar of a round length near a quarter of the view.
  var decade = Math.pow(10, Math.floor(Math.log10(half / 2)));
  var barLength = [5, 2, 1].map(function (m) { return m * decade; }).filter(function (v) { return v <= half / 2; })[0];
  var x1 = xs(c[0] + half) - 12, x0 = x1 - (xs(c[0] + barLength) - xs(c[0]));
  el("line", {x1: x0, x2: x1, y1: 348, y2: 348, stroke: "#555", "stroke-width": 2}, svg);
  text(svg, (x0 + x1) / 2, 342, +(barLength * 100).toPrecision(3) + " cm", {"text-anchor": "middle", fill: "#555"});
  document.getElementById("time-slider").max = String(n - 1);
  drawFrame();
}
function drawFrame3d() {
  var k = state.frame, frame = stick.series.frames[stick.i][nearestFrame(stick.series, k)];
  stick.arm.setAttribute("d", stick.path(frame));
  frame.forEach(function (p, j) { var q = project(p); stick.joints[j].setAttribute("cx", stick.xs(q[0])); stick.joints[j].setAttribute("cy", stick.ys(q[1])); });
}
function setView(azimuth, elevation) {
  view.az = azimuth; view.el = Math.max(-Math.PI / 2, Math.min(Math.PI / 2, elevation));
  if (stick.spatial) drawStick3d(state.s, state.i);
}
function initViews() {
  if (!DATA.spatial) return;
  document.getElementById("views").hidden = false;
  Object.keys(VIEWS).forEach(function (name) {
    document.getElementById("view-" + name).addEventListener("click", function () { setView(VIEWS[name][0] * Math.PI / 180, VIEWS[name][1] * Math.PI / 180); });
  });
  var svg = document.getElementById("stick"), drag = null;
  svg.style.cursor = "grab"; svg.style.touchAction = "none"; svg.style.userSelect = "none";
  svg.addEventListener("pointerdown", function (event) { drag = [event.clientX, event.clientY, view.az, view.el]; svg.setPointerCapture(event.pointerId); });
  svg.addEventListener("pointermove", function (event) {
    if (!drag) return;  // half a turn across the view
    setView(drag[2] - (event.clientX - drag[0]) * Math.PI / 340, drag[3] + (event.clientY - drag[1]) * Math.PI / 340);
  });
  svg.addEventListener("pointerup", function () { drag = null; });
}
function drawFrame() {
  if (!stick.series) return;
  if (stick.spatial) { drawFrame3d(); showTime(); return; }
  var k = state.frame, p = armPoints(stick.series, stick.i, k);
  stick.arm.setAttribute("d", linePath(stick.xs, stick.ys, p.map(function (q) { return q[0]; }), p.map(function (q) { return q[1]; })));
  p.forEach(function (q, j) { stick.joints[j].setAttribute("cx", stick.xs(q[0])); stick.joints[j].setAttribute("cy", stick.ys(q[1])); });
  showTime();
}
function showTime() {
  var k = state.frame;
  var label = "t = " + stick.series.t[k].toFixed(2) + " s";
  stick.clock.textContent = label;
  document.getElementById("time-label").textContent = label;
  document.getElementById("time-slider").value = String(k);
  moveCursors();
}
function setFrame(k) { state.frame = Math.max(0, Math.min(k, stick.series.t.length - 1)); drawFrame(); }
function play(on) {
  state.playing = on;
  var button = document.getElementById("play");
  button.textContent = on ? "Pause" : "Play";
  button.setAttribute("aria-pressed", on ? "true" : "false");
  if (on) { state.last = null; state.pos = state.frame >= stick.series.t.length - 1 ? 0 : state.frame; requestAnimationFrame(step); }
}
function step(now) {
  if (!state.playing) return;
  if (state.last === null) state.last = now;
  var n = stick.series.t.length;
  state.pos += (now - state.last) / 1000 * n / PLAY_SECONDS;
  state.last = now;
  if (state.pos > n - 1) state.pos = 0;  // loop
  setFrame(Math.floor(state.pos));
  requestAnimationFrame(step);
}

// ---------------------------------------------------------------- convergence
function drawConvergence() {
  var svg = document.getElementById("convergence");
  clear(svg);
  var box = {x: 78, y: 14, w: 500, h: 310};
  var runs = SERIES.filter(function (s) { return s.kind === "run" && s.convergence.evaluations; });
  if (!runs.length) { text(svg, 300, 180, "no convergence.csv", {"text-anchor": "middle"}); return; }
  var evals = [], works = [];
  runs.forEach(function (s) { evals = evals.concat(s.convergence.evaluations); works = works.concat(s.convergence.best_work); });
  var techniques = SERIES.filter(function (s) { return s.kind === "techniques"; })[0];
  var levels = techniques ? techniques.work.slice() : [];
  SERIES.forEach(function (s) { if (s.bound) levels.push(s.bound); });
  var we = extent(works.concat(levels), true);
  var log = we[1] / we[0] > 3;
  var wd = padded(we[0], we[1], log, 0.05);
  var ee = extent(evals, false);
  var xs = scale(0, ee[1] * 1.02, box.x, box.x + box.w, false), ys = scale(wd[0], wd[1], box.y + box.h, box.y, log);
  axes(svg, box, xs, ys, "evaluations", DATA.axes.convergence, {ylabelOffset: 62});
  if (techniques) techniques.work.forEach(function (w, i) {
    el("line", {x1: box.x, x2: box.x + box.w, y1: ys(w), y2: ys(w), stroke: techniques.colors[i], "stroke-dasharray": "5 3"}, svg);
    // Labels staggered along the line: linear and bilinear have nearly the same W.
    text(svg, box.x + box.w - 4 - 64 * i, ys(w) - 3, techniques.labels[i], {"text-anchor": "end", fill: techniques.colors[i]});
  });
  var drawnBounds = [];
  SERIES.forEach(function (s) { if (s.bound && drawnBounds.indexOf(s.bound) < 0) {
    drawnBounds.push(s.bound);
    el("line", {x1: box.x, x2: box.x + box.w, y1: ys(s.bound), y2: ys(s.bound), stroke: "#000", "stroke-dasharray": "6 4"}, svg);
    text(svg, box.x + 4, ys(s.bound) - 3, "lower bound", {});
  }});
  SERIES.forEach(function (s, si) {
    if (s.kind !== "run" || !s.convergence.evaluations) return;
    el("path", {d: stepsPath(xs, ys, s.convergence.evaluations, s.convergence.best_work), fill: "none", stroke: s.color, "stroke-width": si === state.s ? 2.6 : 1.4, "stroke-opacity": si === state.s || runs.length === 1 ? 1 : 0.55, "data-testid": "convergence-" + si}, svg);
  });
  text(svg, box.x, box.y + box.h + 48, runs.length > 1 ? "one line per run; the selected point's run is thicker" : "", {fill: "#666"});
}

// ---------------------------------------------------------------- configs
function drawConfigs() {
  var host = document.getElementById("configs");
  SERIES.forEach(function (s, si) {
    if (s.kind !== "run") return;
    var details = document.createElement("details");
    details.id = "config-" + si; details.setAttribute("data-testid", "config-" + si);
    var summary = document.createElement("summary"); summary.textContent = s.name + " (config.yaml)";
    var pre = document.createElement("pre"); pre.textContent = s.config_text;
    details.appendChild(summary); details.appendChild(pre); host.appendChild(details);
  });
}

// ---------------------------------------------------------------- selection
function select(s, i) {
  var series = SERIES[s];
  state.s = s; state.i = i;
  fillDetail(s, i);
  placeRing();
  state.frame = Math.min(state.frame, series.t.length - 1);
  drawHistories(s, i);
  drawStick(s, i);
  drawConvergence();
  SERIES.forEach(function (other, si) {  // only the selected run's config is open
    var details = document.getElementById("config-" + si);
    if (details) details.open = si === s;
  });
  document.getElementById("detail").setAttribute("data-selected", s + "-" + i);
}

// The neighbour along the selected series (fronts are ordered by increasing work).
function stepPoint(delta) {
  var n = SERIES[state.s].work.length;
  var i = Math.max(0, Math.min(n - 1, state.i + delta));
  if (i !== state.i) select(state.s, i);
}

function init() {
  document.getElementById("title").textContent = DATA.title + ": front explorer";
  var runs = SERIES.filter(function (s) { return s.kind === "run"; });
  var points = runs.reduce(function (a, s) { return a + s.front_size; }, 0);
  var shown = runs.reduce(function (a, s) { return a + s.work.length; }, 0);
  var bound = boundsKnown() ? "" : "; no lower bound on W available";
  var thinned = shown < points ? " (" + shown + " shown, evenly along each front)" : "";
  document.getElementById("subtitle").textContent = runs.length + " run" + (runs.length > 1 ? "s" : "") + ", " + points + " front points" + thinned + "; robot " + DATA.robot + bound + ".";
  buildDetail();
  document.getElementById("front").addEventListener("mouseleave", hideTooltip);
  drawFront();
  drawConvergence();
  drawConfigs();
  initViews();
  document.getElementById("play").addEventListener("click", function () { play(!state.playing); });
  document.getElementById("zoom").addEventListener("click", function () {
    state.zoom = !state.zoom;
    this.textContent = state.zoom ? "Show the techniques and the bound" : "Zoom on the front";
    drawFront();
  });
  document.getElementById("prev-point").addEventListener("click", function () { stepPoint(-1); });
  document.getElementById("next-point").addEventListener("click", function () { stepPoint(1); });
  document.addEventListener("keydown", function (event) {
    if (event.target && event.target.tagName === "INPUT") return;  // the slider uses the arrows
    if (event.key === "ArrowLeft") stepPoint(-1);
    else if (event.key === "ArrowRight") stepPoint(1);
  });
  document.getElementById("time-slider").addEventListener("input", function (event) { play(false); setFrame(parseInt(event.target.value, 10)); });
  // Start on the lowest-work point of all runs (else the first technique).
  var best = null;
  SERIES.forEach(function (s, si) { if (s.kind === "run") s.work.forEach(function (w, i) { if (best === null || w < SERIES[best[0]].work[best[1]]) best = [si, i]; }); });
  if (best === null) best = [SERIES.length - 1, 0];
  select(best[0], best[1]);
  document.body.setAttribute("data-ready", "true");
}
init();
})();
