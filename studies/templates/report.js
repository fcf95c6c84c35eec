// Sortable tables and an image check, inline so the page works offline from its folder.
// Click a header to sort by it (numbers by value, text alphabetically; again to reverse).
// A URL hash "#sort=TABLE:COLUMN[:desc]" sorts on load (COLUMN counts from 0).
// After load, <body data-images="ok"> when every <img> decoded, else "broken:N".
(function () {
  "use strict";
  function cellValue(td) {
    var raw = td.hasAttribute("data-value") ? td.getAttribute("data-value") : td.textContent;
    var text = raw.trim();
    var num = text === "" ? NaN : Number(text);
    return { num: num, text: text.toLowerCase() };
  }
  function sortTable(table, col, descending) {
    var body = table.tBodies[0];
    if (!body) { return; }
    var rows = Array.prototype.slice.call(body.rows).filter(function (r) {
      return !r.classList.contains("total");
    });
    var pinned = Array.prototype.slice.call(body.rows).filter(function (r) {
      return r.classList.contains("total");
    });
    var numeric = rows.every(function (r) {
      var v = cellValue(r.cells[col]);
      return v.text === "" || !isNaN(v.num);
    });
    var keyed = rows.map(function (r, i) { return { row: r, v: cellValue(r.cells[col]), i: i }; });
    keyed.sort(function (a, b) {
      var c;
      if (numeric) {
        var x = isNaN(a.v.num) ? Infinity : a.v.num, y = isNaN(b.v.num) ? Infinity : b.v.num;
        c = x < y ? -1 : x > y ? 1 : 0;
      } else {
        c = a.v.text < b.v.text ? -1 : a.v.text > b.v.text ? 1 : 0;
      }
      if (descending) { c = -c; }
      return c !== 0 ? c : a.i - b.i;  // stable
    });
    keyed.forEach(function (k) { body.appendChild(k.row); });
    pinned.forEach(function (r) { body.appendChild(r); });
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th, j) {
      if (j === col) { th.setAttribute("aria-sort", descending ? "descending" : "ascending"); }
      else { th.removeAttribute("aria-sort"); }
    });
  }
  function setUp() {
    Array.prototype.forEach.call(document.querySelectorAll("table.sortable"), function (table) {
      if (!table.tHead) { return; }
      Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th, j) {
        th.classList.add("sortable");
        th.addEventListener("click", function () {
          sortTable(table, j, th.getAttribute("aria-sort") === "ascending");
        });
      });
    });
    var m = /sort=([^:&]+):(\d+)(:desc)?/.exec(window.location.hash);
    if (m) {
      var t = document.getElementById(decodeURIComponent(m[1]));
      if (t) { sortTable(t, parseInt(m[2], 10), !!m[3]); }
    }
  }
  function checkImages() {
    var imgs = document.images, broken = 0;
    Array.prototype.forEach.call(imgs, function (img) {
      var ok = img.complete && img.naturalWidth > 0;
      img.setAttribute("data-loaded", ok ? "1" : "0");
      if (!ok) { broken += 1; }
    });
    document.body.setAttribute("data-images", broken === 0 ? "ok" : "broken:" + broken);
    document.body.setAttribute("data-image-count", String(imgs.length));
  }
  document.addEventListener("DOMContentLoaded", setUp);
  window.addEventListener("load", checkImages);
})();
