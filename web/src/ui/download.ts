/** Hands `data` to the browser as a file download named `name`. */
export function download(data: BlobPart, name: string, type: string): void {
  const url = URL.createObjectURL(new Blob([data], { type }));
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
  // The click has handed the URL over; revoking later rather than at once keeps Safari happy.
  window.setTimeout(() => URL.revokeObjectURL(url), 10_000);
}
