// cbfcert report template: renders the document model (reports/model.py) from JSON.
//
// Compiled by reports/pdf.py with sys.inputs.model = the model's JSON file name (in the
// same directory as this template and the figures). Strings from the model are shown as
// text, never evaluated as markup; only the "m" (math) fields, which reports/ builds from
// validated numbers and fixed symbols, are evaluated, in math mode.

#let model = json(sys.inputs.at("model", default: "model.json"))

// Box colour by tone: green established, red refuted/violated, amber undecided.
#let tone-colors = (
  "good": rgb("#1a7f37"),
  "bad": rgb("#b42318"),
  "undecided": rgb("#a15c00"),
)
#let accent = rgb("#1f4e79")

#set document(title: model.head.title, author: "cbfcert")
#set page(
  paper: "a4",
  margin: (x: 2cm, top: 2.2cm, bottom: 2.2cm),
  header: context {
    if counter(page).get().first() > 1 [
      #set text(size: 8pt, fill: luma(90))
      #model.head.title #h(1fr) cbfcert report
      #line(length: 100%, stroke: 0.4pt + luma(170))
    ]
  },
  footer: context [
    #set text(size: 8pt, fill: luma(90))
    #model.at("created_text", default: model.created) #h(1fr) page #counter(page).display("1") of #counter(page).final().first()
  ],
)
#set text(font: "Libertinus Serif", size: 10pt, lang: "en")
#set par(justify: true, leading: 0.58em)
#set heading(numbering: "1.1")
// sticky: a heading never ends a page without the first block after it
#show heading.where(level: 1): it => block(above: 1.4em, below: 0.8em, sticky: true)[
  #set text(size: 13pt, fill: accent)
  #it
]
#show heading.where(level: 2): it => block(above: 1.1em, below: 0.6em, sticky: true)[
  #set text(size: 11pt, fill: accent)
  #it
]
#show raw: set text(font: "DejaVu Sans Mono", size: 0.92em)
#show figure.caption: set text(size: 8.5pt)
#show figure: set block(breakable: false)

#let render-span(s) = {
  let kind = s.at("s", default: "")
  if kind == "b" or kind == "bold" { strong(s.t) }
  else if kind == "i" or kind == "italic" { emph(s.t) }
  else if kind == "c" or kind == "code" { raw(s.t) }
  else if kind == "m" or kind == "math" {
    if s.at("m", default: none) != none { eval(s.m, mode: "math") } else { raw(s.t) }
  }
  else { s.t }
}
#let render-spans(xs) = xs.map(render-span).join()

#let render-table(b) = {
  let n = b.header.len()
  let cols = if b.widths == none { (auto,) * n } else { b.widths.map(w => w * 1fr) }
  let al = b.align.clusters().map(a => if a == "r" { right } else if a == "c" { center } else { left })
  let size = if b.small { 7.6pt } else { 9pt }
  set text(size: size)
  set par(justify: false)
  block(breakable: true, width: 100%)[
    #table(
      columns: cols,
      align: (x, y) => al.at(x) + top,
      stroke: (x, y) => (bottom: if y == 0 { 0.7pt + luma(80) } else { 0.3pt + luma(200) }),
      fill: (x, y) => if y == 0 { luma(232) } else if calc.odd(y) { none } else { luma(248) },
      inset: (x: 4pt, y: 3pt),
      table.header(..b.header.map(h => strong(h))),
      ..b.rows.map(r => r.map(cell => render-spans(cell))).flatten(),
    )
    #if b.caption != "" { align(center, text(size: 8pt, emph(b.caption))) }
  ]
}

#let render-verdict(v) = {
  let c = tone-colors.at(v.at("tone", default: "undecided"), default: rgb("#a15c00"))
  block(width: 100%, fill: c.lighten(88%), stroke: 1.2pt + c, radius: 4pt, inset: 10pt,
        breakable: false)[
    #text(size: 17pt, weight: "bold", fill: c)[Verdict: #v.label]
    #for ln in v.lines [
      #par(justify: false, render-spans(ln))
    ]
  ]
}

#let fig-counter = counter("cbfcert-figure")

#let render-block(b) = {
  let t = b.type
  if t == "heading" { heading(level: b.level, b.text) }
  else if t == "para" { par(render-spans(b.spans)) }
  else if t == "list" {
    list(..b.items.map(it => par(justify: false, render-spans(it))))
  }
  else if t == "table" { render-table(b) }
  else if t == "math" { math.equation(block: true, numbering: none, eval(b.typst, mode: "math")) }
  else if t == "code" {
    block(width: 100%, fill: luma(246), stroke: 0.4pt + luma(200), inset: 6pt, radius: 2pt,
          breakable: true)[
      #set text(size: if b.small { 7pt } else { 8.5pt })
      #set par(justify: false)
      #raw(b.text, block: true, lang: if b.lang == "" { none } else { b.lang })
    ]
  }
  else if t == "figure" {
    figure(image(b.png, width: b.width * 100%), caption: [#b.caption], kind: image,
           supplement: [Figure])
  }
  else if t == "verdict" { render-verdict(b) }
  else if t == "pagebreak" { pagebreak(weak: true) }
  else { panic("unknown block type " + t) }
}

// ---- title block --------------------------------------------------------------------
#block(width: 100%, below: 1em)[
  #set par(justify: false)
  #text(size: 19pt, weight: "bold", fill: accent, model.head.title)
  #if model.head.subtitle != "" [
    #v(-0.3em)
    #text(size: 10.5pt, fill: luma(70), model.head.subtitle)
  ]
  #v(0.2em)
  #line(length: 100%, stroke: 0.8pt + accent)
  #set text(size: 9pt)
  #grid(
    columns: (auto, 1fr),
    column-gutter: 10pt,
    row-gutter: 5pt,
    ..model.head.facts.map(f => (strong(f.at(0)), render-spans(f.at(1)))).flatten(),
  )
]

#if model.verdict != none { render-verdict(model.verdict) }

// ---- body -------------------------------------------------------------------------------
#for sec in model.sections {
  heading(level: 1, sec.title)
  for b in sec.blocks { render-block(b) }
}
