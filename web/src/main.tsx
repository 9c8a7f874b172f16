import { StrictMode } from 'react';
import { createRoot } from 'react-dom/client';
import { App } from './App';
import './gen/testHook'; // window.__amdGen for the Playwright generation checks
import './styles.css';

const root = document.getElementById('root');
if (root === null) throw new Error('index.html has no #root element');
createRoot(root).render(
  <StrictMode>
    <App />
  </StrictMode>,
);
